//! Linear and minimal homography estimation, `x_j ≃ H x_i`.
//!
//! Each correspondence `x_i = (u, v, 1) ↔ x_j = (u', v', 1)` gives two independent rows of
//! `x_j × H x_i = 0`, linear in the row-major entries `h = vec_r(H)`:
//! `[0ᵀ, −x_iᵀ, v' x_iᵀ] h = 0` and `[x_iᵀ, 0ᵀ, −u' x_iᵀ] h = 0`.
//! The third row is a combination of these two whenever `x_j` is finite, which it always is
//! here, so nothing is lost by dropping it.

use crate::error::{MvgError, Result};
use crate::estimate::fundamental::{
    check_correspondences, from_row_major, quadratic_monomials, standardize_pairs, RANK_TOL,
};
use crate::geom::{hom, Mat3, Vec2, Vec3};
use crate::linalg::{homogeneous_null_vector9_with_normal, NULL_VECTOR_ANGLE_TOL};
use nalgebra::{Matrix3, SMatrix, SVector};

/// The two DLT rows of one correspondence (see the module documentation).
#[inline]
fn dlt_rows(xi: &Vec2, xj: &Vec2) -> [[f64; 9]; 2] {
    let (u, v) = (xi.x, xi.y);
    let (up, vp) = (xj.x, xj.y);
    [
        [0.0, 0.0, 0.0, -u, -v, -1.0, vp * u, vp * v, vp],
        [u, v, 1.0, 0.0, 0.0, 0.0, -up * u, -up * v, -up],
    ]
}

/// The 3 × 3 blocks `[M_1, M_u', M_v', M_{u'² + v'²}]` of `AᵀA` for the weighted DLT rows, from
/// low-order moments (a third of the work of summing the rows' outer products). With
/// `x = (u, v, 1)` and `M_s = Σ_k w_k² s_k x_k x_kᵀ`, the rows `w [0ᵀ, −xᵀ, v' xᵀ]` and
/// `w [xᵀ, 0ᵀ, −u' xᵀ]` sum to `AᵀA = [[M_1, 0, −M_u'], [0, M_1, −M_v'], [−M_u', −M_v',
/// M_{u'² + v'²}]]`.
fn dlt_blocks(xi: &[Vec2], xj: &[Vec2], weights: Option<&[f64]>) -> [Matrix3<f64>; 4] {
    // Moments of the monomials of x (u², uv, u, v², v, 1) times 1, u', v', u'² + v'².
    let mut moments = [[0.0; 6]; 4];
    for (k, (pi, pj)) in xi.iter().zip(xj).enumerate() {
        let w2 = weights.map_or(1.0, |w| w[k] * w[k]);
        let q = quadratic_monomials(pi).map(|v| v * w2);
        for (m, s) in moments.iter_mut().zip([1.0, pj.x, pj.y, pj.norm_squared()]) {
            m.iter_mut().zip(&q).for_each(|(m, q)| *m += s * q);
        }
    }
    const MONOMIAL: [[usize; 3]; 3] = [[0, 1, 2], [1, 3, 4], [2, 4, 5]];
    moments.map(|m| Matrix3::from_fn(|r, c| m[MONOMIAL[r][c]]))
}

/// `AᵀA` (9 × 9) from its blocks ([`dlt_blocks`]).
fn dlt_normal_matrix([m, u, v, w]: &[Matrix3<f64>; 4]) -> SMatrix<f64, 9, 9> {
    let mut n = SMatrix::<f64, 9, 9>::zeros();
    for (r, c, block, sign) in [
        (0, 0, m, 1.0),
        (3, 3, m, 1.0),
        (0, 6, u, -1.0),
        (6, 0, u, -1.0),
        (3, 6, v, -1.0),
        (6, 3, v, -1.0),
        (6, 6, w, 1.0),
    ] {
        n.fixed_view_mut::<3, 3>(r, c).copy_from(&(block * sign));
    }
    n
}

/// Newton steps of [`block_null_vector`]; from `λ = 0` two or three reach rounding.
const SECULAR_STEPS: usize = 8;

/// True when the symmetric `a` is positive definite: its leading principal minors are
/// positive (Sylvester's criterion); returns the determinant with it.
fn positive_definite(a: &Matrix3<f64>) -> Option<f64> {
    let d = a.determinant();
    let positive =
        a[(0, 0)] > 0.0 && a[(0, 0)] * a[(1, 1)] - a[(0, 1)] * a[(1, 0)] > 0.0 && d > 0.0;
    positive.then_some(d)
}

/// The Schur complement `S(λ) = W − λI − U P U − V P V`, `P = (M − λI)⁻¹`, of `AᵀA − λI` on
/// its last block, with `P U` and `P V`; `None` when `M − λI` is not positive definite.
fn schur(
    [m, u, v, w]: &[Matrix3<f64>; 4],
    lambda: f64,
) -> Option<(Matrix3<f64>, Matrix3<f64>, Matrix3<f64>)> {
    let shifted = m - Matrix3::identity() * lambda;
    positive_definite(&shifted)?;
    let p = shifted.try_inverse()?;
    let (pu, pv) = (p * u, p * v);
    let s = w - Matrix3::identity() * lambda - u * pu - v * pv;
    Some(((s + s.transpose()) * 0.5, pu, pv))
}

/// The unit eigenvector of the smallest eigenvalue of `AᵀA` from its blocks, certified accurate
/// to [`NULL_VECTOR_ANGLE_TOL`], or `None` (the caller then takes the general 9 × 9 path).
///
/// An eigenpair `(λ, h)` of `AᵀA` with `λ < λ_min(M_1)` has `h_1 = P U h_3`, `h_2 = P V h_3` and
/// `S(λ) h_3 = 0` ([`schur`]): the smallest eigenvalue is the first root of `μ(λ)`, the smallest
/// eigenvalue of `S(λ)`, which decreases with slope `−‖h‖²/‖h_3‖²` (and is concave), so
/// Newton's method from `λ = 0` climbs to it from below. `h_3` is refreshed at each step by
/// the adjugate of `S(λ)` (`adj S = Σ_i (Π_{j≠i} μ_j) v_i v_iᵀ`, dominated by the eigenvector
/// of the smallest `μ`), and `μ` is its Rayleigh quotient. The proof mirrors the general one:
/// with `θ` the Rayleigh quotient and `r` the residual of `h`, the angle to the true vector is
/// at most `‖r‖ / (λ_8 − θ)`, and `λ_8 > τ = θ + ‖r‖ / tol` holds when `M_1 − τI` and
/// `S(τ) + c h_3 h_3ᵀ` (`c` the scale of the matrix) are positive definite: the inertia of
/// `AᵀA − τI` is that of its two `M_1 − τI` blocks plus that of their Schur complement `S(τ)`
/// (Haynsworth), and a rank-one lift leaves at most one eigenvalue of `S(τ)` `≤ 0` behind.
fn block_null_vector(blocks: &[Matrix3<f64>; 4]) -> Option<SVector<f64, 9>> {
    let [m, u, v, w] = blocks;
    let scale = 2.0 * m.trace() + w.trace();
    if !(scale > 0.0 && scale.is_finite()) {
        return None;
    }
    let (mut lambda, mut h3) = (0.0, None::<Vec3>);
    let mut h = None;
    for _ in 0..SECULAR_STEPS {
        let (s, pu, pv) = schur(blocks, lambda)?;
        let adj = crate::estimate::residuals::cofactor(&s);
        let next = match h3 {
            Some(prev) => adj * prev,
            None => {
                let k = (0..3).fold(0, |b, k| {
                    if adj.column(k).norm_squared() > adj.column(b).norm_squared() {
                        k
                    } else {
                        b
                    }
                });
                adj.column(k).into_owned()
            }
        };
        let n = next.norm();
        if !(n > 0.0 && n.is_finite()) {
            return None;
        }
        let x3 = next / n;
        let (x1, x2) = (pu * x3, pv * x3);
        let step = x3.dot(&(s * x3)) / (1.0 + x1.norm_squared() + x2.norm_squared());
        lambda += step;
        h3 = Some(x3);
        h = Some((x1, x2, x3));
        if step.abs() <= 4.0 * f64::EPSILON * scale {
            break;
        }
    }
    let (h1, h2, h3) = h?;
    let mut x = SVector::<f64, 9>::zeros();
    x.fixed_rows_mut::<3>(0).copy_from(&h1);
    x.fixed_rows_mut::<3>(3).copy_from(&h2);
    x.fixed_rows_mut::<3>(6).copy_from(&h3);
    let x = x.normalize();
    let (a, b, c) = (
        x.fixed_rows::<3>(0),
        x.fixed_rows::<3>(3),
        x.fixed_rows::<3>(6),
    );
    let mut nx = SVector::<f64, 9>::zeros();
    nx.fixed_rows_mut::<3>(0).copy_from(&(m * a - u * c));
    nx.fixed_rows_mut::<3>(3).copy_from(&(m * b - v * c));
    nx.fixed_rows_mut::<3>(6)
        .copy_from(&(w * c - u * a - v * b));
    let theta = x.dot(&nx);
    let tau = theta + (nx - x * theta).norm() / NULL_VECTOR_ANGLE_TOL;
    let (s, _, _) = schur(blocks, tau)?;
    positive_definite(&(s + h3 * h3.transpose() * scale))?;
    Some(x)
}

/// The sign and scale convention of every estimated homography: unit Frobenius norm and
/// `H[2][2] > 0`; when `|H[2][2]| ≤ 1e-12 ‖H‖` (the origin of image `i` maps to, or near, the
/// line at infinity, so that sign is meaningless), the entry of largest magnitude is made
/// positive instead. The zero matrix is returned unchanged.
pub fn normalize_homography(h: &Mat3) -> Mat3 {
    let n = h.norm();
    if !(n > 0.0 && n.is_finite()) {
        return *h;
    }
    let pivot = if h[(2, 2)].abs() > 1e-12 * n {
        h[(2, 2)]
    } else {
        h.iter()
            .copied()
            .fold(0.0f64, |m, v| if v.abs() > m.abs() { v } else { m })
    };
    if pivot < 0.0 {
        -h / n
    } else {
        h / n
    }
}

/// Linear DLT homography in the coordinates given (no standardization), `x_j ≃ H x_i`.
///
/// `H` is the unit null vector of the `2n × 9` system of the module documentation (both rows
/// of point `k` multiplied by `weights[k]` when given), reshaped row-major, normalized by
/// [`normalize_homography`]. The null vector is the smallest eigenvector of the normal matrix
/// (formed from moments of the points), found through its 3 × 3 blocks when it can be
/// certified there (standardized data with a well-separated spectrum), else by
/// [`homogeneous_null_vector9_with_normal`] (the certified 9 × 9 eigenvector, or Givens QR of
/// the rows and an SVD of the 9×9 factor).
///
/// Returns `None` with fewer than 4 points, mismatched lengths (points or weights), a
/// non-finite value, or a rank-deficient system: `σ_8 ≤ 1e-10 σ_1`, as for three collinear
/// points out of four or all points on one line. Use standardized coordinates (as
/// [`homography_dlt`] does) for that test and the fit to be meaningful.
pub fn homography_dlt_raw(xi: &[Vec2], xj: &[Vec2], weights: Option<&[f64]>) -> Option<Mat3> {
    if xi.len() != xj.len() || xi.len() < 4 || weights.is_some_and(|w| w.len() != xi.len()) {
        return None;
    }
    let blocks = dlt_blocks(xi, xj, weights);
    if let Some(h) = block_null_vector(&blocks) {
        return Some(normalize_homography(&from_row_major(&h)));
    }
    let h = homogeneous_null_vector9_with_normal(
        &dlt_normal_matrix(&blocks),
        |sink| {
            for (k, (pi, pj)) in xi.iter().zip(xj).enumerate() {
                let w = weights.map_or(1.0, |w| w[k]);
                for row in dlt_rows(pi, pj) {
                    sink(&row.map(|v| v * w));
                }
            }
        },
        RANK_TOL,
    )?;
    Some(normalize_homography(&from_row_major(&h)))
}

/// Relative collinearity threshold of [`homography_4point_raw`]: a triangle whose doubled
/// area is at most this fraction of the square of its longest side (its height at most this
/// fraction of that side) counts as collinear.
const COLLINEAR_TOL: f64 = 1e-10;

/// `det[a, b, c]` of three homogenized points (twice the signed triangle area), or `None`
/// when the triangle is numerically flat (see [`COLLINEAR_TOL`]).
#[inline]
fn triangle_det(a: &Vec3, b: &Vec3, c: &Vec3) -> Option<f64> {
    let d = a.dot(&b.cross(c));
    let longest = (a - b)
        .norm_squared()
        .max((b - c).norm_squared())
        .max((c - a).norm_squared());
    (d.abs() > COLLINEAR_TOL * longest).then_some(d)
}

/// The matrix `B` with `B e_1 ≃ p_1, B e_2 ≃ p_2, B e_3 ≃ p_3, B (1,1,1)ᵀ ≃ p_4`: the projective
/// frame of four points, `None` when three of them are collinear.
///
/// With `D = det[p_1 p_2 p_3]`, Cramer's rule gives `p_4 = Σ_k (D_k / D) p_k` where `D_k`
/// replaces `p_k` by `p_4`; then `B = [D_1 p_1, D_2 p_2, D_3 p_3]` (the common factor `1/D` is
/// dropped). The four determinants are the four triangles of the points, so all of them
/// being non-zero is exactly the general-position condition.
fn projective_frame(p: &[Vec2]) -> Option<Mat3> {
    let [a, b, c, d] = [hom(&p[0]), hom(&p[1]), hom(&p[2]), hom(&p[3])];
    triangle_det(&a, &b, &c)?;
    let d1 = triangle_det(&d, &b, &c)?;
    let d2 = triangle_det(&a, &d, &c)?;
    let d3 = triangle_det(&a, &b, &d)?;
    Some(Mat3::from_columns(&[a * d1, b * d2, c * d3]))
}

/// Minimal homography from exactly four correspondences in the coordinates given,
/// `x_j ≃ H x_i`.
///
/// Each four-point set is mapped to the canonical projective basis
/// (`e_1, e_2, e_3, (1, 1, 1)`) by its frame matrix `B` and the two frames are composed:
/// `H = B_j adj(B_i)` (the adjugate is `B_i⁻¹` up to scale, so no division occurs). The
/// result is normalized by [`normalize_homography`]; it equals [`homography_dlt_raw`] on the
/// same four points.
///
/// Returns `None` when there are not exactly 4 pairs, a value is not finite, or three of the
/// four points in either image are numerically collinear (a triangle's height below 1e-10
/// of its longest side; the test is invariant to the scale and position of the coordinates).
pub fn homography_4point_raw(xi: &[Vec2], xj: &[Vec2]) -> Option<Mat3> {
    if xi.len() != 4 || xj.len() != 4 {
        return None;
    }
    if !xi.iter().chain(xj).all(|p| p.iter().all(|v| v.is_finite())) {
        return None;
    }
    let bi = projective_frame(xi)?;
    let bj = projective_frame(xj)?;
    let adj = crate::estimate::residuals::cofactor(&bi).transpose();
    Some(normalize_homography(&(bj * adj)))
}

/// True when the (standardized, so centred) points lie on one line: the smaller eigenvalue of
/// their scatter matrix is at most `1e-20` times the larger (a spread across the line below
/// `1e-10` of the spread along it). A collinear image leaves the DLT either rank deficient or
/// fitting a singular `H`, so it is refused explicitly.
fn all_collinear(points: &[Vec2]) -> bool {
    let s = points
        .iter()
        .fold(nalgebra::Matrix2::zeros(), |m, p| m + p * p.transpose());
    let e = s.symmetric_eigenvalues();
    e.min() <= 1e-20 * e.max()
}

/// Normalized DLT homography from `n ≥ 4` pixel correspondences, `x_j ≃ H x_i`.
///
/// Both images are Hartley-standardized (`x' = T x`), [`homography_dlt_raw`] runs there and
/// the result is returned to pixels as `H = T_j⁻¹ H' T_i`, with unit Frobenius norm and
/// `H[2][2] > 0` ([`normalize_homography`]). The estimate is equivariant under similarities of
/// either image. It minimizes an algebraic error; with noise, refine it with a geometric
/// cost such as [`crate::estimate::residuals::sampson_homography_sq`].
///
/// Errors:
/// - [`MvgError::InvalidInput`]: the lengths differ, fewer than 4 pairs, non-finite values;
/// - [`MvgError::Degenerate`]: all points of one image coincide or are collinear, the system
///   is rank deficient (for example all but one point on a line, in both images), so the
///   homography is not determined, or the fitted `H` is singular (`σ_3 ≤ 1e-10 σ_1` in
///   standardized coordinates: for example three of four points collinear in one image only).
pub fn homography_dlt(xi: &[Vec2], xj: &[Vec2]) -> Result<Mat3> {
    check_correspondences(xi, xj, 4, false, "the homography DLT")?;
    let (ti, tj, si, sj) = standardize_pairs(xi, xj)?;
    if all_collinear(&si) || all_collinear(&sj) {
        return Err(MvgError::degenerate(
            "all points of one image are collinear, so no invertible homography maps one \
             image onto the other",
            "add correspondences of points off that line",
        ));
    }
    let h = homography_dlt_raw(&si, &sj, None).ok_or_else(|| {
        MvgError::degenerate(
            "the homography DLT system is rank deficient: the points are collinear (or all \
             but one lie on a line) in at least one image, so the homography is not determined",
            "add correspondences with at least four points in general position, no three \
             collinear",
        )
    })?;
    // The algebraic fit can be exact yet singular (three of four points collinear in one
    // image only: H = x_4 lᵀ kills the line l); no invertible H fits such data.
    let sv = h.singular_values();
    if sv.min() <= RANK_TOL * sv.max() {
        return Err(MvgError::degenerate(
            "the best-fitting homography is singular: points collinear in one image (for \
             example three of four) are not collinear in the other, so no invertible \
             homography maps them",
            "check the correspondences, or add points in general position, no three collinear",
        ));
    }
    Ok(normalize_homography(&(tj.t_inv * h * ti.t)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::residuals::{symmetric_transfer_sq, transfer_sq};
    use crate::geom::{dehom, projective_distance};
    use crate::metrics::ml_estimation_floor;
    use crate::synth::{self, Noise, Protocol, SynthOptions};
    use crate::tensor::homography_from_cameras;
    use crate::testing::assert_per_trial;

    /// The two views of a seeded planar scene (protocol F) and the true plane homography.
    fn planar_views(seed: u64, sigma: f64) -> (Vec<Vec2>, Vec<Vec2>, Mat3) {
        let noise = if sigma > 0.0 {
            Noise::Gaussian { sigma }
        } else {
            Noise::None
        };
        let opts = SynthOptions::seeded(seed).with_views(2).with_noise(noise);
        let s = synth::generate(Protocol::Plane, &opts).unwrap();
        let n = s.points.len();
        let xi = (0..n).map(|t| s.tracks.get(0, t).unwrap()).collect();
        let xj = (0..n).map(|t| s.tracks.get(1, t).unwrap()).collect();
        let p = s.projective_cameras();
        let h = homography_from_cameras(&p[0], &p[1], &s.plane.unwrap());
        (xi, xj, normalize_homography(&h))
    }

    fn dist(a: &Mat3, b: &Mat3) -> f64 {
        projective_distance(a.as_slice(), b.as_slice())
    }

    #[test]
    fn noise_free_planar_scene_gives_the_plane_homography() {
        for seed in 0..20 {
            let (xi, xj, truth) = planar_views(seed, 0.0);
            // The ground truth itself maps the points (guards the orientation of the test).
            for (a, b) in xi.iter().zip(&xj) {
                assert!(transfer_sq(&truth, a, b) < 1e-16);
            }
            let h = homography_dlt(&xi, &xj).unwrap();
            assert!(dist(&h, &truth) < 1e-9, "seed {seed}: {}", dist(&h, &truth));
            assert!((h - truth).norm() < 1e-9, "seed {seed}: sign convention");
            assert!(h[(2, 2)] > 0.0 && (h.norm() - 1.0).abs() < 1e-14);
            let h4 = homography_dlt(&xi[..4], &xj[..4]).unwrap();
            assert!(dist(&h4, &truth) < 1e-9, "seed {seed}, 4 points");
        }
    }

    #[test]
    fn four_point_solver_equals_the_dlt_on_four_points() {
        for seed in 0..20 {
            let (xi, xj, truth) = planar_views(50 + seed, 0.5);
            // Noisy points: the 4-point solution interpolates them exactly, as does the DLT.
            let h4 = homography_4point_raw(&xi[..4], &xj[..4]).unwrap();
            let hd = homography_dlt(&xi[..4], &xj[..4]).unwrap();
            assert!((h4 - hd).norm() < 1e-9, "seed {seed}: {}", (h4 - hd).norm());
            for (a, b) in xi[..4].iter().zip(&xj[..4]) {
                assert!(symmetric_transfer_sq(&h4, a, b) < 1e-14);
            }
            // And noise-free points give the truth.
            let (yi, yj, _) = planar_views(50 + seed, 0.0);
            let h = homography_4point_raw(&yi[4..8], &yj[4..8]).unwrap();
            assert!(dist(&h, &truth) < 1e-9, "seed {seed}");
        }
    }

    #[test]
    fn equivariant_under_pixel_similarities() {
        let (xi, xj, _) = planar_views(3, 1.0);
        let h = homography_dlt(&xi, &xj).unwrap();
        let (si, di, sj, dj) = (1000.0, Vec2::new(2e5, -6e5), 0.05, Vec2::new(-9.0, 4.0));
        let yi: Vec<Vec2> = xi.iter().map(|p| p * si + di).collect();
        let yj: Vec<Vec2> = xj.iter().map(|p| p * sj + dj).collect();
        let g = homography_dlt(&yi, &yj).unwrap();
        let ai = Mat3::new(si, 0.0, di.x, 0.0, si, di.y, 0.0, 0.0, 1.0);
        let aj = Mat3::new(sj, 0.0, dj.x, 0.0, sj, dj.y, 0.0, 0.0, 1.0);
        let expected = aj * h * ai.try_inverse().unwrap();
        assert!(dist(&g, &expected) < 1e-8, "{}", dist(&g, &expected));
        let g4 = homography_4point_raw(&yi[..4], &yj[..4]).unwrap();
        let h4 = homography_4point_raw(&xi[..4], &xj[..4]).unwrap();
        let e4 = aj * h4 * ai.try_inverse().unwrap();
        assert!(dist(&g4, &e4) < 1e-8, "{}", dist(&g4, &e4));
    }

    #[test]
    fn noisy_fit_is_close_to_the_truth() {
        // σ = 0.5 px on the 40 plane points of protocol F, 50 seeds: the RMS deviation of the
        // DLT's transfer from the true one at the true points stays within 3 times the 2D
        // estimation floor √2 σ √(8 / 4n) of an 8-parameter fit (one seed may miss).
        let sigma = 0.5;
        let mut rms = vec![];
        for seed in 0..50 {
            let (xi, xj, truth) = planar_views(seed, sigma);
            let (yi, _, _) = planar_views(seed, 0.0);
            let h = homography_dlt(&xi, &xj).unwrap();
            let sq: f64 = yi
                .iter()
                .map(|p| {
                    let a = dehom(&(h * hom(p))).unwrap();
                    let b = dehom(&(truth * hom(p))).unwrap();
                    (a - b).norm_squared()
                })
                .sum();
            let floor = 2f64.sqrt() * ml_estimation_floor(sigma, 8, 4 * yi.len());
            rms.push((sq / yi.len() as f64).sqrt() / floor);
        }
        assert_per_trial(&rms, 3.0, 1, "RMS transfer deviation / estimation floor");
    }

    #[test]
    fn collinear_points_are_degenerate() {
        let line: Vec<Vec2> = (0..6)
            .map(|k| Vec2::new(10.0 * k as f64, 3.0 + 5.0 * k as f64))
            .collect();
        let off: Vec<Vec2> = vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(100.0, 5.0),
            Vec2::new(30.0, 90.0),
            Vec2::new(120.0, 110.0),
            Vec2::new(60.0, 40.0),
            Vec2::new(10.0, 70.0),
        ];
        let e = homography_dlt(&line, &off).unwrap_err();
        assert!(matches!(e, MvgError::Degenerate { .. }), "{e}");
        assert!(homography_dlt(&off, &line).unwrap_err().is_degenerate());
        // Three of four collinear, in either image.
        let three = [line[0], line[2], line[5], Vec2::new(-20.0, 50.0)];
        assert!(homography_4point_raw(&three, &off[..4]).is_none());
        assert!(homography_4point_raw(&off[..4], &three).is_none());
        assert!(homography_dlt(&three, &off[..4])
            .unwrap_err()
            .is_degenerate());
        // Three collinear in both images (consistent data, x_j = H x_i): the 7 independent
        // equations leave a pencil of solutions.
        let hh = Mat3::new(0.9, 0.1, 12.0, -0.05, 1.1, -8.0, 1e-4, 2e-4, 1.0);
        let mapped: Vec<Vec2> = three
            .iter()
            .map(|p| dehom(&(hh * hom(p))).unwrap())
            .collect();
        assert!(homography_4point_raw(&three, &mapped).is_none());
        let (_, _, si, sj) = standardize_pairs(&three, &mapped).unwrap();
        assert!(homography_dlt_raw(&si, &sj, None).is_none());
        assert!(homography_dlt(&three, &mapped).unwrap_err().is_degenerate());
        // Collinearity is judged relative to the point spread, not in absolute pixels.
        let tiny: Vec<Vec2> = off[..4].iter().map(|p| p * 1e-6).collect();
        assert!(homography_4point_raw(&tiny, &off[..4]).is_some());
    }

    #[test]
    fn bad_input_is_invalid() {
        let (xi, xj, _) = planar_views(1, 0.0);
        let invalid = |r: Result<Mat3>| matches!(r, Err(MvgError::InvalidInput { .. }));
        assert!(invalid(homography_dlt(&xi[..5], &xj[..6])));
        assert!(invalid(homography_dlt(&xi[..3], &xj[..3])));
        let mut bad = xi.clone();
        bad[0].x = f64::NEG_INFINITY;
        assert!(invalid(homography_dlt(&bad, &xj)));
        assert!(homography_4point_raw(&bad[..4], &xj[..4]).is_none());
        assert!(homography_4point_raw(&xi[..5], &xj[..5]).is_none());
        assert!(homography_dlt_raw(&xi[..3], &xj[..3], None).is_none());
        assert!(homography_dlt_raw(&xi, &xj, Some(&[1.0; 3])).is_none());
    }

    /// The block solver agrees with the general 9 × 9 one on noisy, weighted, standardized
    /// data of 50 scenes (whole sets and 8-point subsets).
    #[test]
    fn block_solver_matches_the_general_null_vector() {
        for seed in 0..50 {
            let (xi, xj, _) = planar_views(300 + seed, 1.0);
            let (_, _, si, sj) = standardize_pairs(&xi, &xj).unwrap();
            let w: Vec<f64> = (0..si.len()).map(|k| 0.2 + (k % 5) as f64 * 0.3).collect();
            for (a, b, w) in [(&si[..], &sj[..], Some(&w[..])), (&si[..8], &sj[..8], None)] {
                let blocks = dlt_blocks(a, b, w);
                let fast = block_null_vector(&blocks).expect("certified");
                let general = homogeneous_null_vector9_with_normal(
                    &dlt_normal_matrix(&blocks),
                    |_| {},
                    RANK_TOL,
                )
                .unwrap();
                let gap = (fast - general).norm().min((fast + general).norm());
                assert!(gap < 1e-9, "seed {seed}: {gap}");
            }
        }
    }

    #[test]
    fn weights_can_remove_points() {
        let (xi, xj, _) = planar_views(5, 0.0);
        let (_, _, si, sj) = standardize_pairs(&xi, &xj).unwrap();
        let mut w = vec![1.0; xi.len()];
        assert!(homography_dlt_raw(&si, &sj, Some(&w)).is_some());
        // Corrupt one point and give it zero weight: the fit is exact again.
        let mut sj2 = sj.clone();
        sj2[0] += Vec2::new(0.3, -0.2);
        w[0] = 0.0;
        let h = homography_dlt_raw(&si, &sj2, Some(&w)).unwrap();
        let hs = homography_dlt_raw(&si, &sj, None).unwrap();
        assert!(dist(&h, &hs) < 1e-12);
        // Only three points with non-zero weight: not determined.
        let w3: Vec<f64> = (0..xi.len())
            .map(|k| if k < 3 { 1.0 } else { 0.0 })
            .collect();
        assert!(homography_dlt_raw(&si, &sj, Some(&w3)).is_none());
    }
}
