//! The normalized 8-point algorithm (Longuet-Higgins, with Hartley's standardization) and the
//! pieces shared by every linear two-view estimator: input checks, per-image standardization,
//! the epipolar design row, the rank-2 projection and the sign convention of `F`.
//!
//! Each correspondence `x_i ↔ x_j` gives one equation linear in the nine entries of `F`:
//! `x_jᵀ F x_i = (x_j ⊗ x_i) · vec_r(F) = 0`, with `vec_r` the row-major stacking
//! (`f[3b + a] = F[b][a]`).

use crate::error::{MvgError, Result};
use crate::geom::{Mat3, Vec2};
use crate::linalg::homogeneous_null_vector9_with_normal;
use crate::standardize::{hartley_of, ImageTransform};
use nalgebra::{SMatrix, SVector};

/// Relative rank threshold of the linear two-view solvers: a design matrix whose second
/// smallest singular value (8-point, DLT) or last pivot (7-point) is at most `RANK_TOL` times
/// its largest is treated as having more than the minimal null space. In standardized
/// coordinates exactly degenerate data give ratios near 1e-16 and well-posed data ratios far
/// above 1e-6, so the threshold sits safely between them; in raw pixel coordinates the
/// columns of the design differ in scale by up to `max|x|²`, which narrows the gap, hence the
/// advice to standardize first.
pub(crate) const RANK_TOL: f64 = 1e-10;

pub(crate) use crate::estimate::pairs::check_correspondences;

/// Hartley standardization of both images of a set of correspondences: the transforms
/// `T_i`, `T_j` and the standardized points `T_i x_i`, `T_j x_j`.
///
/// Errors with [`MvgError::Degenerate`] when all points of one image coincide.
pub(crate) fn standardize_pairs(
    xi: &[Vec2],
    xj: &[Vec2],
) -> Result<(ImageTransform, ImageTransform, Vec<Vec2>, Vec<Vec2>)> {
    let ti = hartley_of(xi)?;
    let tj = hartley_of(xj)?;
    let si = xi.iter().map(|p| ti.apply_point(p)).collect();
    let sj = xj.iter().map(|p| tj.apply_point(p)).collect();
    Ok((ti, tj, si, sj))
}

/// The epipolar design row `x_j ⊗ x_i` (with `x = (u, v, 1)`): its dot product with the
/// row-major entries of `F` is `x_jᵀ F x_i`.
#[inline]
pub(crate) fn epipolar_row(xi: &Vec2, xj: &Vec2) -> [f64; 9] {
    [
        xj.x * xi.x,
        xj.x * xi.y,
        xj.x,
        xj.y * xi.x,
        xj.y * xi.y,
        xj.y,
        xi.x,
        xi.y,
        1.0,
    ]
}

/// The 3×3 matrix whose row-major entries are `f` (`M[b][a] = f[3b + a]`).
#[inline]
pub(crate) fn from_row_major(f: &SVector<f64, 9>) -> Mat3 {
    Mat3::new(f[0], f[1], f[2], f[3], f[4], f[5], f[6], f[7], f[8])
}

/// Closest rank-2 matrix to `f` in Frobenius norm (Eckart–Young: SVD with the smallest singular
/// value set to 0), scaled to unit Frobenius norm. The sign is whatever the SVD gives; apply
/// [`normalize_fundamental`] for the library's convention. The zero matrix is returned as is.
pub fn enforce_rank2(f: &Mat3) -> Mat3 {
    if !f.iter().all(|v| v.is_finite()) {
        return *f;
    }
    let svd = f.svd(true, true);
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
        return *f;
    };
    let mut s = svd.singular_values;
    s[2] = 0.0;
    let g = u * Mat3::from_diagonal(&s) * vt;
    let n = g.norm();
    if n > 0.0 {
        g / n
    } else {
        g
    }
}

/// The scale and sign convention of every estimated fundamental matrix: unit Frobenius norm,
/// and the entry of largest magnitude positive (the first such entry in row-major order on
/// exact ties).
///
/// `F` is only defined up to scale, so this picks one representative; the sign is
/// discontinuous only where two entries of opposite sign have equal magnitude. The zero
/// matrix is returned unchanged.
pub fn normalize_fundamental(f: &Mat3) -> Mat3 {
    let n = f.norm();
    if !(n > 0.0 && n.is_finite()) {
        return *f;
    }
    // Row-major order: the column-major entries of the transpose.
    let largest = f
        .transpose()
        .iter()
        .fold(0.0f64, |m, &v| if v.abs() > m.abs() { v } else { m });
    if largest < 0.0 {
        -f / n
    } else {
        f / n
    }
}

/// Linear least-squares fundamental matrix in the coordinates given (no standardization).
///
/// `F` is the unit null vector of the `n × 9` design matrix with rows `x_j ⊗ x_i`
/// (`x = (u, v, 1)`; row `k` multiplied by `weights[k]` when given), reshaped row-major, then
/// projected to rank 2 by [`enforce_rank2`] and normalized by [`normalize_fundamental`].
///
/// Numerics ([`crate::linalg::homogeneous_null_vector9`]): the 9×9 normal matrix of the
/// design and its smallest eigenvector when that is provably accurate to 1e-11 rad
/// (standardized data); otherwise — near-degenerate data, or raw pixel coordinates, where forming `AᵀA`
/// would square an already large condition number — the rows are folded into a 9×9
/// triangular factor by Givens rotations (QR without storing the design) and only that
/// factor goes through an SVD, which makes the rank test.
///
/// Returns `None` when there are fewer than 8 correspondences, the lengths (or the weights'
/// length) differ, a value is not finite, or the null space is more than one-dimensional,
/// tested as `σ_8 ≤ 1e-10 σ_1` — meaningful in standardized coordinates; in raw pixels
/// well-posed data can come close to it (see [`fundamental_8point`], which standardizes).
pub fn fundamental_linear_raw(xi: &[Vec2], xj: &[Vec2], weights: Option<&[f64]>) -> Option<Mat3> {
    if xi.len() != xj.len() || xi.len() < 8 || weights.is_some_and(|w| w.len() != xi.len()) {
        return None;
    }
    let id = ImageTransform::identity();
    epipolar_null_matrix(xi, xj, weights, &id, &id).map(|f| rank2_unit(&f))
}

/// The closest rank-2 matrix to `f`, at unit Frobenius norm.
fn rank2_unit(f: &Mat3) -> Mat3 {
    normalize_fundamental(&enforce_rank2(f))
}

/// The unit least-squares null vector of the weighted epipolar design of `T_i x_i ↔ T_j x_j`
/// (rows `w_k (T_j x_j ⊗ T_i x_i)`), as the matrix of its row-major entries, before any
/// projection; `None` when the null space is more than one-dimensional (`σ_8 ≤ 10⁻¹⁰ σ_1`) or
/// a value is not finite. The normal matrix comes from moments ([`epipolar_normal_matrix`]);
/// the rows are only formed again if its eigenvector cannot be certified
/// ([`crate::linalg::homogeneous_null_vector9`]).
pub(crate) fn epipolar_null_matrix(
    xi: &[Vec2],
    xj: &[Vec2],
    weights: Option<&[f64]>,
    ti: &ImageTransform,
    tj: &ImageTransform,
) -> Option<Mat3> {
    let f = homogeneous_null_vector9_with_normal(
        &epipolar_normal_matrix(xi, xj, weights, ti, tj),
        |sink| {
            for (k, (pi, pj)) in xi.iter().zip(xj).enumerate() {
                let w = weights.map_or(1.0, |w| w[k]);
                let row = epipolar_row(&ti.apply_point(pi), &tj.apply_point(pj));
                sink(&row.map(|v| v * w));
            }
        },
        RANK_TOL,
    )?;
    Some(from_row_major(&f))
}

/// Index of the product `a_p a_r` (`p, r ∈ {0, 1, 2}`) among the six distinct quadratic
/// monomials `[a₀², a₀a₁, a₀a₂, a₁², a₁a₂, a₂²]` of a 3-vector.
const QUADRATIC_MONOMIAL: [[usize; 3]; 3] = [[0, 1, 2], [1, 3, 4], [2, 4, 5]];

/// The six quadratic monomials of `(u, v, 1)`, in the order of [`QUADRATIC_MONOMIAL`].
#[inline]
pub(crate) fn quadratic_monomials(p: &Vec2) -> [f64; 6] {
    [p.x * p.x, p.x * p.y, p.x, p.y * p.y, p.y, 1.0]
}

/// The normal matrix `Σ_k w_k² r_k r_kᵀ` of the epipolar rows `r_k = a_k ⊗ b_k`
/// (`a = T_j x_j`, `b = T_i x_i`, homogeneous), from moments instead of outer products.
///
/// Because `r rᵀ = (a aᵀ) ⊗ (b bᵀ)`, entry `(3p+q, 3r+s)` is `Σ w² a_p a_r b_q b_s`: a sum of
/// products of one quadratic monomial of `a` and one of `b`. Only the 6 × 6 table of those
/// sums is accumulated (36 products per correspondence rather than 45 for the upper
/// triangle of `r rᵀ`, with no row to build), and the 81 entries are read from it.
pub(crate) fn epipolar_normal_matrix(
    xi: &[Vec2],
    xj: &[Vec2],
    weights: Option<&[f64]>,
    ti: &ImageTransform,
    tj: &ImageTransform,
) -> SMatrix<f64, 9, 9> {
    let mut moments = [[0.0f64; 6]; 6];
    for (k, (pi, pj)) in xi.iter().zip(xj).enumerate() {
        let w = weights.map_or(1.0, |w| w[k]);
        let a = quadratic_monomials(&tj.apply_point(pj)).map(|v| v * (w * w));
        let b = quadratic_monomials(&ti.apply_point(pi));
        for (row, ap) in moments.iter_mut().zip(a) {
            for (m, bq) in row.iter_mut().zip(b) {
                *m += ap * bq;
            }
        }
    }
    SMatrix::from_fn(|r, c| {
        moments[QUADRATIC_MONOMIAL[r / 3][c / 3]][QUADRATIC_MONOMIAL[r % 3][c % 3]]
    })
}

/// The normalized 8-point algorithm: `F` from `n ≥ 8` pixel correspondences, `x_jᵀ F x_i = 0`.
///
/// Each image is standardized (Hartley: centroid to 0, mean distance √2, `x' = T x`), the
/// linear fit [`fundamental_linear_raw`] is solved and projected to rank 2 in standardized
/// coordinates, and the result is returned to pixels as `F = T_jᵀ F' T_i`, with unit Frobenius
/// norm and the largest-magnitude entry positive ([`normalize_fundamental`]). The rank-2 step
/// is done in standardized coordinates because the Frobenius norm is only meaningful where
/// all entries have comparable units. The estimate is equivariant under independent
/// similarities of the two images.
///
/// Errors:
/// - [`MvgError::InvalidInput`]: the lengths differ, fewer than 8 correspondences, or a
///   non-finite coordinate;
/// - [`MvgError::Degenerate`]: all points of one image coincide, or the design matrix has a
///   null space of dimension > 1 (for example all points on one world plane, or points and
///   camera centres on a critical surface), so the data admit more than one fundamental
///   matrix.
pub fn fundamental_8point(xi: &[Vec2], xj: &[Vec2]) -> Result<Mat3> {
    check_correspondences(xi, xj, 8, false, "the 8-point algorithm")?;
    let (ti, tj) = (hartley_of(xi)?, hartley_of(xj)?);
    let f = epipolar_null_matrix(xi, xj, None, &ti, &tj).map(|f| rank2_unit(&f));
    eight_point_to_pixels(f, &ti, &tj)
}

/// The last step of the 8-point algorithm: the standardized fit `f` (`None` when the design
/// had a larger null space) back in pixels, `F = T_jᵀ F' T_i`, normalized.
fn eight_point_to_pixels(
    f: Option<Mat3>,
    ti: &ImageTransform,
    tj: &ImageTransform,
) -> Result<Mat3> {
    let f = f.ok_or_else(|| {
        MvgError::degenerate(
            "the epipolar design matrix has a null space of dimension > 1, so the \
             correspondences do not determine a unique fundamental matrix (points on one \
             world plane, repeated points, or a critical configuration)",
            "add correspondences of points off the dominant plane, spread over the images",
        )
    })?;
    Ok(normalize_fundamental(&(tj.t.transpose() * f * ti.t)))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::estimate::residuals::sampson_fundamental_sq;
    use crate::estimate::robust::chi2_quantile;
    use crate::geom::projective_distance;
    use crate::metrics::{
        fundamental_dof, fundamental_measurements, gfr_fundamental, ml_residual_floor,
    };
    use crate::synth::{self, Noise, Protocol, Scene, SynthOptions};
    use crate::tensor::fundamental_from_cameras;
    use crate::testing::assert_per_trial;

    /// The two views of a seeded cone scene (protocol E) with `n` points and the true `F_10`
    /// (normalized); shared by the two-view estimator tests.
    pub(crate) fn two_views(seed: u64, n: usize, sigma: f64) -> (Vec<Vec2>, Vec<Vec2>, Mat3) {
        let noise = if sigma > 0.0 {
            Noise::Gaussian { sigma }
        } else {
            Noise::None
        };
        let opts = SynthOptions::seeded(seed)
            .with_views(2)
            .with_points(n)
            .with_noise(noise);
        let s: Scene = synth::generate(Protocol::Cone, &opts).unwrap();
        let xi = (0..n).map(|t| s.tracks.get(0, t).unwrap()).collect();
        let xj = (0..n).map(|t| s.tracks.get(1, t).unwrap()).collect();
        let p = s.projective_cameras();
        (
            xi,
            xj,
            normalize_fundamental(&fundamental_from_cameras(&p[0], &p[1])),
        )
    }

    fn dist(a: &Mat3, b: &Mat3) -> f64 {
        projective_distance(a.as_slice(), b.as_slice())
    }

    /// `x' = s x + d` in homogeneous form.
    fn similarity(s: f64, d: Vec2) -> Mat3 {
        Mat3::new(s, 0.0, d.x, 0.0, s, d.y, 0.0, 0.0, 1.0)
    }

    #[test]
    fn noise_free_recovers_true_f() {
        for seed in 0..50 {
            let (xi, xj, truth) = two_views(seed, 30, 0.0);
            let f = fundamental_8point(&xi, &xj).unwrap();
            assert!(dist(&f, &truth) < 1e-9, "seed {seed}: {}", dist(&f, &truth));
            // The fixed convention makes the result equal, not just proportional.
            assert!(
                (f - truth).norm() < 1e-9,
                "seed {seed}: sign or scale differs"
            );
            assert!((f.norm() - 1.0).abs() < 1e-14);
            assert!(f.determinant().abs() < 1e-14);
            // Exactly 8 points are enough.
            let f8 = fundamental_8point(&xi[..8], &xj[..8]).unwrap();
            assert!(dist(&f8, &truth) < 1e-8, "seed {seed}, 8 points");
        }
    }

    #[test]
    fn equivariant_under_pixel_similarities() {
        for seed in 0..50 {
            let (xi, xj, _) = two_views(seed, 40, 1.0);
            let f = fundamental_8point(&xi, &xj).unwrap();
            let (ai, aj) = (
                similarity(1000.0, Vec2::new(-3e5, 7e4)),
                similarity(0.01, Vec2::new(12.0, -5.0)),
            );
            let map = |a: &Mat3, p: &Vec2| {
                Vec2::new(a[(0, 0)] * p.x + a[(0, 2)], a[(1, 1)] * p.y + a[(1, 2)])
            };
            let yi: Vec<Vec2> = xi.iter().map(|p| map(&ai, p)).collect();
            let yj: Vec<Vec2> = xj.iter().map(|p| map(&aj, p)).collect();
            let g = fundamental_8point(&yi, &yj).unwrap();
            // x_jᵀ F x_i = (A_j x_j)ᵀ G (A_i x_i) for all pairs  ⇔  G ≃ A_j⁻ᵀ F A_i⁻¹.
            let expected = normalize_fundamental(
                &(aj.try_inverse().unwrap().transpose() * f * ai.try_inverse().unwrap()),
            );
            assert!(
                dist(&g, &expected) < 1e-8,
                "seed {seed}: {}",
                dist(&g, &expected)
            );
        }
    }

    #[test]
    fn noisy_fit_has_sampson_error_near_the_noise_floor() {
        // With σ = 0.5 px the squared Sampson error of each correspondence under the true F is
        // σ² χ²₁-distributed, and an ML fit of n pairs leaves a mean of σ² (1 − 7/n), the
        // square of the floor 2·ml_residual_floor(σ, 3n + 7, 4n). On each of 50 seeds the
        // linear fit of n = 300 pairs is within ± 3 standard deviations of χ²₂₉₃/293 of that
        // floor (0.75–1.25) and below the truth's mean (it fits the noise as the optimum
        // does); one seed may miss each.
        let sigma = 0.5;
        let n = 300;
        let floor = 2.0 * ml_residual_floor(sigma, fundamental_dof(n), fundamental_measurements(n));
        let (mut ratio, mut to_truth, mut gfr) = (vec![], vec![], vec![]);
        for seed in 0..50 {
            let (xi, xj, truth) = two_views(seed, n, sigma);
            let f = fundamental_8point(&xi, &xj).unwrap();
            let mean = |g: &Mat3| {
                xi.iter()
                    .zip(&xj)
                    .map(|(a, b)| sampson_fundamental_sq(g, a, b))
                    .sum::<f64>()
                    / n as f64
            };
            let (fit, true_mean) = (mean(&f), mean(&truth));
            ratio.push((fit / (floor * floor) - 1.0).abs());
            to_truth.push(fit / true_mean);
            let (ci, cj, _) = two_views(seed, n, 0.0);
            gfr.push(gfr_fundamental(&f, &ci, &cj, sigma));
        }
        assert_per_trial(&ratio, 0.25, 1, "|mean Sampson² / ML floor² − 1|");
        assert_per_trial(
            &to_truth,
            1.02,
            1,
            "mean Sampson² of the fit / of the truth",
        );
        // Against the noise-free points the linear fit stays within 1.5 times the ML
        // estimate's χ²₇ bound (its loss against ML on this geometry is small).
        assert_per_trial(
            &gfr,
            1.5 * chi2_quantile(7, 0.999),
            1,
            "GFR of the linear fit",
        );
    }

    #[test]
    fn weights_multiply_rows() {
        for seed in 0..50 {
            let (xi, xj, _) = two_views(seed, 20, 0.0);
            // Any non-zero weights leave an exact solution unchanged …
            let w: Vec<f64> = (0..20).map(|k| 0.5 + k as f64).collect();
            let (_, _, si, sj) = standardize_pairs(&xi, &xj).unwrap();
            let f = fundamental_linear_raw(&si, &sj, None).unwrap();
            let fw = fundamental_linear_raw(&si, &sj, Some(&w)).unwrap();
            assert!(dist(&f, &fw) < 1e-9);
            // … while weighting all but 7 rows by 0 leaves a two-dimensional null space.
            let mut w0 = vec![0.0; 20];
            w0[..7].fill(1.0);
            assert!(fundamental_linear_raw(&si, &sj, Some(&w0)).is_none());
            assert!(fundamental_linear_raw(&si, &sj, Some(&w[..19])).is_none());
        }
    }

    #[test]
    fn rank2_projection_is_the_closest_rank2_matrix() {
        let m = Mat3::new(3.0, 1.0, 0.5, -2.0, 4.0, 1.0, 0.25, 0.5, 2.0);
        let g = enforce_rank2(&m);
        assert!(g.determinant().abs() < 1e-15);
        assert!((g.norm() - 1.0).abs() < 1e-15);
        // The residual m − s g is orthogonal to g and has norm σ_3 at the best scale s.
        let s = m.dot(&g);
        let sv = m.singular_values();
        assert!(((m - g * s).norm() - sv[2]).abs() < 1e-12);
        // Convention: largest entry positive, unit norm, sign-invariant.
        let n = normalize_fundamental(&(-7.0 * m));
        assert!((n - m / m.norm()).norm() < 1e-15);
        assert_eq!(normalize_fundamental(&Mat3::zeros()), Mat3::zeros());
    }

    #[test]
    fn planar_scene_is_degenerate() {
        for seed in 0..50 {
            let opts = SynthOptions::seeded(seed)
                .with_views(2)
                .with_noise(Noise::None);
            let s = synth::generate(Protocol::Plane, &opts).unwrap();
            let n = s.points.len();
            let xi: Vec<Vec2> = (0..n).map(|t| s.tracks.get(0, t).unwrap()).collect();
            let xj: Vec<Vec2> = (0..n).map(|t| s.tracks.get(1, t).unwrap()).collect();
            let e = fundamental_8point(&xi, &xj).unwrap_err();
            assert!(matches!(e, MvgError::Degenerate { .. }), "seed {seed}: {e}");
        }
    }

    #[test]
    fn bad_input_is_invalid() {
        for seed in 0..50 {
            let (xi, xj, _) = two_views(seed, 10, 0.0);
            let invalid = |r: Result<Mat3>| matches!(r, Err(MvgError::InvalidInput { .. }));
            assert!(invalid(fundamental_8point(&xi[..9], &xj)));
            assert!(invalid(fundamental_8point(&xi[..7], &xj[..7])));
            let mut bad = xi.clone();
            bad[4].y = f64::NAN;
            assert!(invalid(fundamental_8point(&bad, &xj)));
            bad[4].y = f64::INFINITY;
            assert!(invalid(fundamental_8point(&xj, &bad)));
            // Coincident points cannot be standardized.
            let same = vec![Vec2::new(1.0, 2.0); 10];
            assert!(fundamental_8point(&same, &xj).unwrap_err().is_degenerate());
            assert!(fundamental_linear_raw(&xi[..7], &xj[..7], None).is_none());
        }
    }
}
