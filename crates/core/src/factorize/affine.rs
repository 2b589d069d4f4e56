//! Affine factorization (Tomasi–Kanade), the baseline the projective methods are compared
//! with (Triggs, CVPR'96, §5 and Fig. 3).
//!
//! An affine camera maps `X` to `x_ip = M_i X_p + t_i` (`M_i` 2×3). Taking the centroid
//! `t̄_i = (1/n) Σ_p x_ip` of each image as its translation (the image of the centroid of the
//! points, which is put at the origin), the centred measurements
//!
//! ```text
//!        ⎡ x_11 − t̄_1  …  x_1n − t̄_1 ⎤   ⎡ M_1 ⎤
//!   W̃ =  ⎢     ⋮                ⋮     ⎥ = ⎢  ⋮  ⎥ ( X_1 … X_n )        (2m × n)
//!        ⎣ x_m1 − t̄_m  …  x_mn − t̄_m ⎦   ⎣ M_m ⎦
//! ```
//!
//! have rank at most 3; the best rank-3 approximation `W̃ ≈ U_3 Σ_3 V_3ᵀ` (Eckart–Young, the
//! maximum-likelihood affine fit for isotropic Gaussian noise in the frame it is computed
//! in) gives `M = U_3 Σ_3^{1/2}`, `X = Σ_3^{1/2} V_3ᵀ`, up to an affine transformation of
//! space. The cameras are returned as projective 3×4 matrices
//! `P_i = [M_i | t̄_i; 0 0 0 1]` and the points as `(X_p, 1)`, so that they enter the same
//! reprojection and projective-alignment figures as the projective reconstructions.
//!
//! The SVD is faer's thin SVD with sequential kernels (so the result does not depend on the
//! thread count): the matrix has only `2m` rows, and the cost `O(m² n)` is small next to the
//! projective iteration's.
//!
//! Frame: the image points are standardized per image (`x' = T_i x`, an isotropic similarity,
//! so affine data stay affine) and the cameras returned in pixels, `P_i = T_i⁻¹ P'_i`, which
//! keeps the last row `(0, 0, 0, 1)`. With per-image scales `s_i` the fit minimizes
//! `Σ_i s_i² E_i` (`E_i` the squared pixel residuals of image `i`), which differs from the
//! pixel least-squares fit when the images' point spreads differ;
//! [`Standardization::None`] gives the pixel fit (the SVD needs no conditioning beyond the
//! centring).

use super::iterate::{reprojection_error, ReprojectionError};
use crate::error::{MvgError, Result};
use crate::geom::{hom, Mat34, Vec2, Vec3, Vec4};
use crate::linalg::thin_svd;
use crate::standardize::{standardize_views, ImageTransform, Standardization};
use faer::Mat;

/// An affine reconstruction.
#[derive(Debug, Clone)]
pub struct AffineFactorization {
    /// Cameras in pixels, `P_i = T_i⁻¹ [M_i | t̄_i; 0 0 0 1]` (last row `(0, 0, 0, 1)`).
    pub cameras: Vec<Mat34>,
    /// Points `(X_p, 1)`.
    pub points: Vec<Vec4>,
    /// Singular values of the standardized centred matrix `W̃`, decreasing (all `min(2m, n)`).
    pub singular_values: Vec<f64>,
    /// `‖W̃ − M X‖_F / ‖W̃‖_F` (standardized frame).
    pub relative_residual: f64,
    /// Image error in pixels, `‖x_ip − (M_i X_p + t̄_i)‖` (after un-standardization).
    pub reprojection: ReprojectionError,
    /// The standardizing transforms used.
    pub transforms: Vec<ImageTransform>,
}

impl AffineFactorization {
    /// `σ1/σ3`: conditioning of the affine frame.
    pub fn conditioning(&self) -> f64 {
        self.singular_values[0] / self.singular_values[2]
    }

    /// `σ3/σ4`: how close `W̃` is to rank 3 (`+∞` when `σ4` is zero or absent). Perspective
    /// effects lower it.
    pub fn rank_gap(&self) -> f64 {
        match self.singular_values.get(3) {
            Some(&s4) if s4 > 0.0 => self.singular_values[2] / s4,
            _ => f64::INFINITY,
        }
    }
}

/// Tomasi–Kanade affine factorization of complete tracks `points_px[i][p]` (pixels, `m ≥ 2`
/// views of the same `n ≥ 4` points), standardized per image with `standardization` (module
/// documentation).
///
/// Preconditions: complete tracks of finite points. Errors: a view whose points coincide, or
/// a centred matrix of numerical rank below 3 (`σ3 ≤ max(2m, n) ε σ1`: coplanar points or
/// cameras that see the points along parallel rays) or an SVD that fails (degenerate).
pub fn affine_factorize(
    points_px: &[Vec<Vec2>],
    standardization: Standardization,
) -> Result<AffineFactorization> {
    let (m, n) = (points_px.len(), points_px[0].len());
    // The inhomogeneous standardized points (the affine model needs no unit-norm step).
    let transforms = standardize_views(points_px, standardization)?.transforms;
    let std_pts: Vec<Vec<Vec2>> = points_px
        .iter()
        .zip(&transforms)
        .map(|(view, t)| view.iter().map(|q| t.apply_point(q)).collect())
        .collect();
    let centroids: Vec<Vec2> = std_pts
        .iter()
        .map(|v| v.iter().fold(Vec2::zeros(), |a, q| a + q) / n as f64)
        .collect();
    let w = Mat::from_fn(2 * m, n, |r, p| {
        let (i, c) = (r / 2, r % 2);
        std_pts[i][p][c] - centroids[i][c]
    });
    let w_fro = w.norm_l2();
    let (u, s, v) = thin_svd(w.as_ref())?;
    let tol = (2 * m).max(n) as f64 * f64::EPSILON;
    if s.len() < 3 || s[0] <= 0.0 || s[2] <= tol * s[0] {
        return Err(MvgError::degenerate(
            format!(
                "the centred measurement matrix has numerical rank below 3 (σ3/σ1 = {:.1e})",
                if s.len() >= 3 && s[0] > 0.0 { s[2] / s[0] } else { 0.0 }
            ),
            "use points that are not coplanar, seen from viewing directions that are not all parallel",
        ));
    }
    let root = [s[0].sqrt(), s[1].sqrt(), s[2].sqrt()];
    let cameras: Vec<Mat34> = (0..m)
        .map(|i| {
            let p = Mat34::from_fn(|a, b| match (a, b) {
                (2, 3) => 1.0,
                (2, _) => 0.0,
                (_, 3) => centroids[i][a],
                _ => u[(2 * i + a, b)] * root[b],
            });
            transforms[i].unstandardize_camera(&p)
        })
        .collect();
    let points: Vec<Vec4> = (0..n)
        .map(|p| Vec4::from_fn(|b, _| if b < 3 { root[b] * v[(p, b)] } else { 1.0 }))
        .collect();
    // Eckart–Young: the residual of the rank-3 truncation is the norm of σ4, σ5, ….
    let tail: f64 = s[3..].iter().map(|x| x * x).sum();
    let relative_residual = if w_fro > 0.0 {
        tail.sqrt() / w_fro
    } else {
        0.0
    };
    let pixels: Vec<Vec<Vec3>> = points_px
        .iter()
        .map(|v| v.iter().map(hom).collect())
        .collect();
    let reprojection = reprojection_error(&pixels, &cameras, &points, None)?;
    Ok(AffineFactorization {
        cameras,
        points,
        singular_values: s,
        relative_residual,
        reprojection,
        transforms,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::factorize::iterate::tests_support::{pixels, scene};
    use crate::geom::{dehom, Mat4};
    use crate::synth::{cone, ConeParams, Motion, SynthOptions};
    use crate::testing::project;
    use nalgebra::RowVector4;

    /// Exactly affine images of a noise-free protocol E scene: each camera replaced by its
    /// affine (weak-perspective) approximation about the centroid `X̄` of the points,
    /// `[P¹; P²; (0 0 0 P³X̄)] / P³X̄` (rows `Pᵏ`), with the true points and the pixels.
    fn affine_scene(m: usize, n: usize, seed: u64) -> (Vec<Mat34>, Vec<Vec4>, Vec<Vec<Vec2>>) {
        let opts = SynthOptions::seeded(seed).with_views(m).with_points(n);
        let s = cone(&ConeParams::default(), &opts).unwrap();
        let pts = s.homogeneous_points();
        let centroid = pts.iter().sum::<Vec4>() / n as f64;
        let cams: Vec<Mat34> = s
            .projective_cameras()
            .iter()
            .map(|p| {
                let mut a = p / p.row(2).dot(&centroid.transpose());
                a.row_mut(2).copy_from(&RowVector4::new(0.0, 0.0, 0.0, 1.0));
                a
            })
            .collect();
        let px = project(&cams, &pts);
        (cams, pts, px)
    }

    #[test]
    fn exactly_affine_data_are_reproduced_exactly() {
        for scheme in [
            Standardization::Hartley,
            Standardization::TriggsUnitBox,
            Standardization::None,
        ] {
            let (_, truth, px) = affine_scene(7, 40, 3);
            let a = affine_factorize(&px, scheme).unwrap();
            assert!(
                a.reprojection.max < 1e-9,
                "{scheme:?}: {:?}",
                a.reprojection
            );
            assert!(a.relative_residual < 1e-12 && a.rank_gap() > 1e10);
            assert!(a.conditioning().is_finite());
            for p in &a.cameras {
                assert_eq!(p.row(2), RowVector4::new(0.0, 0.0, 0.0, 1.0));
            }
            assert!(a.points.iter().all(|x| x.w == 1.0));
            // The structure is the truth up to a 3D affine map: fit X_true ≈ A X by least
            // squares over all points and check the fit is exact.
            let src = nalgebra::DMatrix::from_fn(40, 4, |p, c| a.points[p][c]);
            let dst = nalgebra::DMatrix::from_fn(40, 3, |p, c| truth[p][c]);
            let sol = src.clone().svd(true, true).solve(&dst, 1e-14).unwrap();
            let resid = (&src * &sol - &dst).norm();
            assert!(resid < 1e-9, "{scheme:?}: {resid}");
            let mut h = Mat4::identity();
            h.fixed_view_mut::<4, 3>(0, 0).copy_from(&sol);
            assert!(h.determinant().abs() > 1e-12);
        }
    }

    #[test]
    fn lateral_motion_is_affine_in_the_images_but_circular_is_not() {
        // Lateral motion with parallel optical axes: λ_ip = Z_p + 200 in every view, so the
        // centred image matrix has rank 3 exactly (an affine image of a projectively distorted
        // structure); circular motion leaves tens of pixels.
        let lat = scene(Motion::Lateral, 0.0, 2);
        let a = affine_factorize(&pixels(&lat.tracks), Standardization::Hartley).unwrap();
        assert!(a.reprojection.max < 1e-8, "{:?}", a.reprojection);
        let circ = scene(Motion::Circular, 0.0, 2);
        let a = affine_factorize(&pixels(&circ.tracks), Standardization::Hartley).unwrap();
        assert!(
            a.reprojection.mean > 10.0 && a.rank_gap() < 100.0,
            "{:?}",
            a.reprojection
        );
    }

    #[test]
    fn degenerate_input_is_refused() {
        let (_, _, px) = affine_scene(4, 10, 1);
        // Coplanar points: rank 2.
        let (cams, mut pts, _) = affine_scene(4, 10, 2);
        for x in &mut pts {
            x.z = 0.5 * x.x - 0.25 * x.y;
        }
        let flat: Vec<Vec<Vec2>> = cams
            .iter()
            .map(|p| pts.iter().map(|x| dehom(&(p * x)).unwrap()).collect())
            .collect();
        let e = affine_factorize(&flat, Standardization::Hartley).unwrap_err();
        assert!(e.is_degenerate(), "{e}");
        // All points of a view coinciding cannot be standardized.
        let mut same = px.clone();
        same[0] = vec![Vec2::new(3.0, 4.0); 10];
        assert!(affine_factorize(&same, Standardization::Hartley)
            .unwrap_err()
            .is_degenerate());
    }

    #[test]
    fn standardize_views_applies_the_scheme() {
        let (_, _, px) = affine_scene(3, 12, 4);
        let h = standardize_views(&px, Standardization::Hartley).unwrap();
        let u = standardize_views(&px, Standardization::TriggsUnitBox).unwrap();
        for (i, view) in px.iter().enumerate() {
            for (p, q) in view.iter().enumerate() {
                assert!((h.x[i][p].z - 1.0).abs() < 1e-15);
                assert!((u.x[i][p].norm() - 1.0).abs() < 1e-12);
                let back = dehom(&(h.transforms[i].t_inv * h.x[i][p])).unwrap();
                assert!((back - q).norm() < 1e-9);
            }
        }
        let mut nan = px.clone();
        nan[1][0].y = f64::INFINITY;
        assert!(standardize_views(&nan, Standardization::Hartley).is_err());
    }
}
