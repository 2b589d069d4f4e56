//! Linear essential matrix from eight or more calibrated correspondences, and the projection of
//! any 3×3 matrix onto the essential manifold (singular values `(1, 1, 0)`).
//!
//! Calibrated (normalized) coordinates `x̂ = K⁻¹ x` throughout; the orientation is that of
//! `F_ji`: `x̂_jᵀ E x̂_i = 0` with `E = [t]× R`, `X_j = R X_i + t` (see [`super::RelativePose`]).

use crate::error::{MvgError, Result};
use crate::estimate::fundamental::eight_point::epipolar_null_matrix;
use crate::estimate::fundamental::normalize_fundamental;
use crate::geom::{Mat3, Vec2};
use crate::standardize::{hartley_of, ImageTransform};
use nalgebra::SVD;

/// Iteration cap for the small SVDs: they converge in a handful of sweeps, and the cap turns a
/// pathological input into `None` instead of an endless loop.
const SVD_MAX_ITERATIONS: usize = 200;

/// SVD `E = U diag(s) Vᵀ` of a 3×3 matrix with `s` in decreasing order; `None` if the input is
/// not finite or the iteration does not converge.
pub(super) fn svd3(e: &Mat3) -> Option<(Mat3, [f64; 3], Mat3)> {
    if !e.iter().all(|v| v.is_finite()) {
        return None;
    }
    let svd = SVD::try_new(*e, true, true, f64::EPSILON, SVD_MAX_ITERATIONS)?;
    let s = svd.singular_values;
    Some((svd.u?, [s[0], s[1], s[2]], svd.v_t?))
}

/// `e` scaled to unit Frobenius norm with its largest-magnitude entry positive (the
/// convention of [`normalize_fundamental`]); `None` for a zero or non-finite matrix.
///
/// This fixes the projective scale of an essential matrix so that equal models compare equal.
pub(super) fn unit_essential(e: &Mat3) -> Option<Mat3> {
    let n = e.norm();
    (n > 0.0 && n.is_finite()).then(|| normalize_fundamental(e))
}

/// The closest essential matrix to `e` in Frobenius norm, up to scale:
/// with the SVD `e = U diag(s₁, s₂, s₃) Vᵀ`, it is `U diag(1, 1, 0) Vᵀ / √2`
/// (unit Frobenius norm), its sign chosen so that its largest-magnitude entry is positive.
///
/// The Frobenius-closest essential matrix is `U diag(σ, σ, 0) Vᵀ` with `σ = (s₁ + s₂) / 2`
/// (essential matrices are exactly those with two equal singular values and a zero one); only
/// its direction matters for a homogeneous model, hence the unit scale.
/// A zero or non-finite `e` has no closest essential matrix and is returned unchanged;
/// a rank-1 `e` gets one of its (non-unique) closest essential matrices.
pub fn project_to_essential(e: &Mat3) -> Mat3 {
    try_project_to_essential(e).unwrap_or(*e)
}

/// [`project_to_essential`], `None` for a zero or non-finite input.
pub(super) fn try_project_to_essential(e: &Mat3) -> Option<Mat3> {
    if e.norm() == 0.0 {
        return None;
    }
    let (u, _, vt) = svd3(e)?;
    let projected = u * Mat3::from_diagonal(&nalgebra::Vector3::new(1.0, 1.0, 0.0)) * vt;
    unit_essential(&projected)
}

/// Linear essential matrix from `n ≥ 8` calibrated correspondences (`x̂ = K⁻¹ x`), without
/// standardization: the unit null vector of the `n × 9` system `w_k x̂_jᵀ E x̂_i = 0`
/// (`weights`, one per correspondence, multiply the rows, so the fit minimizes
/// `Σ (w_k x̂_jᵀ E x̂_i)²`; the rows `x̂_j ⊗ x̂_i` are those of the fundamental matrix), then
/// [`project_to_essential`].
///
/// Orientation `x̂_jᵀ E x̂_i = 0`; unit Frobenius norm, largest entry positive.
/// `None` if the lengths differ, there are fewer than 8 correspondences, a weight is negative
/// or not finite, the data are not finite, or the system is rank deficient (fewer than 8
/// independent rows: points on a plane, pure rotation, repeated points).
pub fn essential_linear_raw(xi: &[Vec2], xj: &[Vec2], weights: Option<&[f64]>) -> Option<Mat3> {
    if xi.len() != xj.len() || xi.len() < 8 {
        return None;
    }
    if let Some(w) = weights {
        if w.len() != xi.len() || !w.iter().all(|v| v.is_finite() && *v >= 0.0) {
            return None;
        }
    }
    let id = ImageTransform::identity();
    try_project_to_essential(&epipolar_null_matrix(xi, xj, weights, &id, &id)?)
}

/// Standardized linear 8-point essential matrix from `n ≥ 8` calibrated correspondences.
///
/// Each image is standardized by a Hartley similarity `T` (centroid to 0, mean distance √2),
/// the linear fit `x'_jᵀ E' x'_i = 0` is solved there, un-standardized as `E = T_jᵀ E' T_i`,
/// and only then projected onto the essential manifold ([`project_to_essential`]) — the
/// similarity does not preserve the essential structure, so projecting earlier would be wrong.
///
/// Orientation `x̂_jᵀ E x̂_i = 0`; unit Frobenius norm, largest entry positive.
/// Errors: [`MvgError::InvalidInput`] for different lengths, fewer than 8 pairs or non-finite
/// coordinates; [`MvgError::Degenerate`] if an image's points all coincide or the system is rank
/// deficient (coplanar scene points, pure rotation, repeated points).
pub fn essential_8point(xi: &[Vec2], xj: &[Vec2]) -> Result<Mat3> {
    crate::estimate::pairs::check_pairs(xi, xj, 8)?;
    let (ti, tj) = (hartley_of(xi)?, hartley_of(xj)?);
    epipolar_null_matrix(xi, xj, None, &ti, &tj)
        .and_then(|e| try_project_to_essential(&(tj.t.transpose() * e * ti.t)))
        .ok_or_else(|| {
            MvgError::degenerate(
                "the linear epipolar system has a null space of dimension ≥ 2 (coplanar scene \
                 points, pure rotation or repeated correspondences)",
                "add correspondences off the dominant plane and with translational parallax, or \
                 use the 5-point solver",
            )
        })
}

/// Pixels to calibrated coordinates: `x̂ = dehom(K⁻¹ (u, v, 1)ᵀ)`.
///
/// `k` must be upper triangular (entries below the diagonal exactly zero) with a non-zero
/// diagonal, and finite; `K[2][2]` need not be 1.
/// Errors: [`MvgError::InvalidInput`] if `k` is not such a matrix or a point is not finite.
pub fn calibrated_points(k: &Mat3, px: &[Vec2]) -> Result<Vec<Vec2>> {
    if !k.iter().all(|v| v.is_finite()) {
        return Err(MvgError::argument("k", "non-finite entry"));
    }
    if k[(1, 0)] != 0.0 || k[(2, 0)] != 0.0 || k[(2, 1)] != 0.0 {
        return Err(MvgError::argument(
            "k",
            "the calibration matrix must be upper triangular",
        ));
    }
    let scale = k.amax();
    if (0..3).any(|i| k[(i, i)].abs() <= 1e-14 * scale) {
        return Err(MvgError::argument(
            "k",
            "the calibration matrix is singular (zero on the diagonal)",
        ));
    }
    // Back-substitution of K (x, y, w)ᵀ = (u, v, 1)ᵀ; the result is affine in (u, v).
    let w = 1.0 / k[(2, 2)];
    px.iter()
        .map(|p| {
            if !p.iter().all(|v| v.is_finite()) {
                return Err(MvgError::argument("px", "non-finite coordinate"));
            }
            let y = (p.y - k[(1, 2)] * w) / k[(1, 1)];
            let x = (p.x - k[(0, 1)] * y - k[(0, 2)] * w) / k[(0, 0)];
            Ok(Vec2::new(x / w, y / w))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::super::decompose::tests::{noise_rng, problem, Motion, Structure, MOTIONS};
    use super::*;
    use crate::camera::intrinsics;
    use crate::geom::hom;
    use crate::geom::projective_distance;
    use crate::testing::{assert_median_in, assert_per_trial};
    use rand::RngExt;

    fn distance(a: &Mat3, b: &Mat3) -> f64 {
        projective_distance(a.as_slice(), b.as_slice())
    }

    fn singular_values(e: &Mat3) -> [f64; 3] {
        svd3(e).unwrap().1
    }

    fn has_essential_singular_values(e: &Mat3) -> bool {
        let s = singular_values(e);
        let h = std::f64::consts::FRAC_1_SQRT_2;
        (s[0] - h).abs() < 1e-12 && (s[1] - h).abs() < 1e-12 && s[2] < 1e-12
    }

    fn is_sign_normalized(e: &Mat3) -> bool {
        e.iter()
            .fold(0.0f64, |m, &v| if v.abs() > m.abs() { v } else { m })
            > 0.0
    }

    fn add_noise(g: &mut rand_chacha::ChaCha8Rng, pts: &mut [Vec2], half_width: f64) {
        for x in pts {
            *x += Vec2::new(
                g.random_range(-half_width..half_width),
                g.random_range(-half_width..half_width),
            );
        }
    }

    #[test]
    fn recovers_e_from_noise_free_points() {
        for trial in 0..60 {
            let n = if trial % 4 == 0 { 8 } else { 20 };
            let p = problem(trial, n, MOTIONS[trial as usize % 3], Structure::Volume);
            let truth = p.pose.essential();
            let e = essential_8point(&p.xi, &p.xj).unwrap();
            assert!(
                distance(&e, &truth) < 1e-9,
                "trial {trial}: {}",
                distance(&e, &truth)
            );
            assert!(has_essential_singular_values(&e) && is_sign_normalized(&e));
            let raw = essential_linear_raw(&p.xi, &p.xj, None).unwrap();
            assert!(distance(&raw, &truth) < 1e-9, "trial {trial} (raw)");
        }
    }

    #[test]
    fn noisy_estimate_is_essential_and_close() {
        // σ = 1e-3 in calibrated units (1 px at a 1000 px focal length), 50 points.
        let mut distances = Vec::new();
        for trial in 0..90 {
            let mut p = problem(trial, 50, MOTIONS[trial as usize % 3], Structure::Volume);
            add_noise(&mut noise_rng(trial), &mut p.xj, 1e-3 * 3f64.sqrt());
            let e = essential_8point(&p.xi, &p.xj).unwrap();
            assert!(
                has_essential_singular_values(&e),
                "{:?}",
                singular_values(&e)
            );
            assert!(is_sign_normalized(&e));
            distances.push(distance(&e, &p.pose.essential()));
        }
        // Each trial's distance to the true E (one of 90 may exceed the bound), and the median.
        let what = "8-point, σ = 1e-3, 50 points: distance to the true E";
        assert_per_trial(&distances, 0.04, 1, what);
        assert_median_in(&distances, 0.0, 0.007, what);
    }

    #[test]
    fn pixels_through_any_calibration_give_the_same_e() {
        for seed in 0..50 {
            let p = problem(seed, 30, MOTIONS[seed as usize % 3], Structure::Volume);
            let ki = intrinsics(800.0, 820.0, 320.0, 240.0, 0.5);
            let kj = intrinsics(1500.0, 1500.0, 1000.0, -50.0, 0.0) * 2.0; // K[2][2] = 2
            let to_px = |k: &Mat3, x: &[Vec2]| -> Vec<Vec2> {
                x.iter()
                    .map(|a| {
                        let y = k * hom(a);
                        y.xy() / y.z
                    })
                    .collect()
            };
            let ci = calibrated_points(&ki, &to_px(&ki, &p.xi)).unwrap();
            let cj = calibrated_points(&kj, &to_px(&kj, &p.xj)).unwrap();
            for (a, b) in ci.iter().zip(&p.xi).chain(cj.iter().zip(&p.xj)) {
                assert!((a - b).norm() < 1e-12);
            }
            let e = essential_8point(&ci, &cj).unwrap();
            assert!(distance(&e, &p.pose.essential()) < 1e-9);
        }
    }

    #[test]
    fn project_to_essential_is_the_closest_unit_essential_matrix() {
        for trial in 0..50 {
            let mut g = noise_rng(trial);
            let m = Mat3::from_fn(|_, _| g.random_range(-1.0..1.0));
            let e = project_to_essential(&m);
            assert!(
                has_essential_singular_values(&e) && is_sign_normalized(&e),
                "trial {trial}"
            );
            // Idempotent, and scale/sign invariant.
            assert!((project_to_essential(&e) - e).norm() < 1e-12);
            assert!((project_to_essential(&(-4.0 * m)) - e).norm() < 1e-12);
            // Closest: no random essential matrix of the same scale is nearer (up to sign).
            let (u, s, vt) = svd3(&m).unwrap();
            let best = u
                * Mat3::from_diagonal(&nalgebra::Vector3::new(1.0, 1.0, 0.0))
                * vt
                * (0.5 * (s[0] + s[1]));
            let d_best = (m - best).norm();
            for k in 0..20 {
                let p = problem(100 * trial + k, 1, Motion::General, Structure::Volume);
                let other = p.pose.essential() * (0.5 * (s[0] + s[1])) * std::f64::consts::SQRT_2;
                assert!((m - other).norm() >= d_best && (m + other).norm() >= d_best);
            }
            assert!(distance(&best, &e) < 1e-12);
        }
        // An exact essential matrix is returned unchanged up to scale.
        for seed in 0..50 {
            let e = problem(seed, 1, MOTIONS[seed as usize % 3], Structure::Volume)
                .pose
                .essential();
            assert!(
                distance(&project_to_essential(&e), &e) < 1e-14,
                "seed {seed}"
            );
        }
        // Zero and non-finite matrices are returned unchanged.
        assert_eq!(project_to_essential(&Mat3::zeros()), Mat3::zeros());
        assert!(project_to_essential(&Mat3::repeat(f64::NAN))[(0, 0)].is_nan());
    }

    #[test]
    fn weights_remove_an_outlier() {
        for seed in 0..50 {
            let mut p = problem(seed, 20, Motion::Sideways, Structure::Volume);
            p.xj[7] += Vec2::new(0.1, -0.05);
            let truth = p.pose.essential();
            let unweighted = essential_linear_raw(&p.xi, &p.xj, None).unwrap();
            assert!(distance(&unweighted, &truth) > 1e-3);
            let mut w = vec![1.0; 20];
            w[7] = 0.0;
            let weighted = essential_linear_raw(&p.xi, &p.xj, Some(&w)).unwrap();
            assert!(distance(&weighted, &truth) < 1e-9);
            // Bad weights and bad shapes.
            assert_eq!(essential_linear_raw(&p.xi, &p.xj, Some(&w[..19])), None);
            w[3] = -1.0;
            assert_eq!(essential_linear_raw(&p.xi, &p.xj, Some(&w)), None);
            w[3] = f64::NAN;
            assert_eq!(essential_linear_raw(&p.xi, &p.xj, Some(&w)), None);
            assert_eq!(essential_linear_raw(&p.xi[..7], &p.xj[..7], None), None);
            assert_eq!(essential_linear_raw(&p.xi, &p.xj[..19], None), None);
        }
    }

    #[test]
    fn errors_and_degenerate_configurations() {
        let invalid = |r: Result<Mat3>| matches!(r, Err(MvgError::InvalidInput { .. }));
        let degenerate = |r: Result<Mat3>| matches!(r, Err(MvgError::Degenerate { .. }));
        for seed in 0..50 {
            let p = problem(seed, 12, MOTIONS[seed as usize % 3], Structure::Volume);
            assert!(invalid(essential_8point(&p.xi[..7], &p.xj[..7])));
            assert!(invalid(essential_8point(&p.xi, &p.xj[..11])));
            let mut bad = p.xi.clone();
            bad[0].x = f64::NAN;
            assert!(invalid(essential_8point(&bad, &p.xj)));
            // All points identical.
            let same = vec![p.xi[0]; 12];
            assert!(degenerate(essential_8point(&same, &same)));
            assert_eq!(essential_linear_raw(&same, &same, None), None);
            // A planar scene and a pure rotation both leave a 3-dimensional null space.
            let planar = problem(seed, 12, Motion::General, Structure::NearPlanar(0.0));
            assert!(degenerate(essential_8point(&planar.xi, &planar.xj)));
            assert_eq!(essential_linear_raw(&planar.xi, &planar.xj, None), None);
            let rotated: Vec<Vec2> =
                p.xi.iter()
                    .map(|a| {
                        let y = p.pose.r * hom(a);
                        y.xy() / y.z
                    })
                    .collect();
            assert!(degenerate(essential_8point(&p.xi, &rotated)));
        }
        // Calibration matrices.
        let px = vec![Vec2::new(10.0, 20.0)];
        let mut k = intrinsics(500.0, 500.0, 320.0, 240.0, 0.0);
        assert!(calibrated_points(&k, &px).is_ok());
        k[(2, 0)] = 1e-3;
        assert!(matches!(
            calibrated_points(&k, &px),
            Err(MvgError::InvalidInput { .. })
        ));
        let mut k = intrinsics(500.0, 0.0, 320.0, 240.0, 0.0);
        assert!(matches!(
            calibrated_points(&k, &px),
            Err(MvgError::InvalidInput { .. })
        ));
        k[(1, 1)] = f64::INFINITY;
        assert!(matches!(
            calibrated_points(&k, &px),
            Err(MvgError::InvalidInput { .. })
        ));
        let k = intrinsics(500.0, 500.0, 320.0, 240.0, 0.0);
        assert!(matches!(
            calibrated_points(&k, &[Vec2::new(f64::NAN, 0.0)]),
            Err(MvgError::InvalidInput { .. })
        ));
    }
}
