//! Statistically optimal estimation of F with `det F = 0` (seed l.1086–1170): the reduced
//! (Sampson, gradient-weighted) estimator and the direct one over corrected points.
//!
//! Both work in Hartley-standardized coordinates with the pixel noise `σ` carried into each
//! image's standardized units, so every residual is a σ-normalized (χ²) quantity:
//! - **reduced**: `e_i = c_i / √(∇c_iᵀ Σ_i ∇c_i)`, `c_i = x_jᵀ F x_i`, the first-order
//!   Mahalanobis distance of the observed pair from the epipolar variety;
//! - **direct**: the state carries corrected points `x̂_i, x̂_j`; each feature system is
//!   eliminated to first order (the constraint Jacobian `a = dc/dx` projects the feature error
//!   onto the constraint normal), leaving a reduced residual `(âᵀr − c − bᵀδF)/‖â‖` for the model
//!   step; after each step the corrected points are projected exactly onto the new epipolar
//!   variety, so the cost is the exact geometric (gold-standard) error and the returned
//!   corrected matches satisfy `x̂_jᵀ F x̂_i = 0`.

use super::eight_point::{fundamental_linear_raw, normalize_fundamental};
use super::manifold::{det_constraint, retract, scale_gauge, vec9};
use crate::error::{MvgError, Result};
use crate::estimate::framework::{fit_implicit, ImplicitModel, SolverOptions, Summary};
use crate::estimate::pairs::StandardizedPairs;
use crate::geom::{Mat3, Vec2, Vec3};
use nalgebra::{DMatrix, Matrix1x4, SMatrix, Vector1, Vector4};

pub use crate::estimate::framework::OptimalMethod;

/// Options of the optimal two-view estimators ([`fundamental_optimal`],
/// [`crate::estimate::homography::homography_optimal`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OptimalOptions {
    /// Reduced or direct. Default direct.
    pub method: OptimalMethod,
    /// Image noise σ (pixels, per coordinate, both images). Scales the covariance and the
    /// χ² costs; it does not move the estimate under the squared loss. Default 1.
    pub sigma_px: f64,
    /// Search control and robust kernel.
    pub solver: SolverOptions,
    /// Starting point (pixels); default: the normalized linear estimate (8-point for F, DLT
    /// for H).
    pub initial: Option<Mat3>,
}

impl Default for OptimalOptions {
    fn default() -> Self {
        Self {
            method: OptimalMethod::Direct,
            sigma_px: 1.0,
            solver: SolverOptions::default(),
            initial: None,
        }
    }
}

/// The result of [`fundamental_optimal`].
#[derive(Debug, Clone)]
pub struct OptimalFundamental {
    /// F in pixels, unit Frobenius norm, largest-magnitude entry positive, `det F = 0`.
    pub f: Mat3,
    /// First-order covariance of `F` as a row-major 9-vector in that gauge (rank 7), for
    /// the given σ.
    pub covariance: SMatrix<f64, 9, 9>,
    /// Squared normalized error of each correspondence at the solution (`χ²`, in units of σ²):
    /// Sampson for the reduced method, exact geometric for the direct one.
    pub residuals_sq: Vec<f64>,
    /// Corrected matches `(x̂_i, x̂_j)` in pixels with `x̂_jᵀ F x̂_i = 0` (direct method only).
    pub corrected: Option<(Vec<Vec2>, Vec<Vec2>)>,
    /// The search report.
    pub summary: Summary,
}

/// F-specific conversions between pixel and standardized coordinates.
impl StandardizedPairs {
    /// Pixel F → standardized: `F' = T_j⁻ᵀ F T_i⁻¹`, rank 2, unit norm.
    pub fn to_standardized(&self, f: &Mat3) -> Mat3 {
        super::eight_point::enforce_rank2(&(self.tj.t_inv.transpose() * f * self.ti.t_inv))
    }

    /// Standardized F' → pixels: `F = T_jᵀ F' T_i`, normalized.
    pub fn to_pixels(&self, f: &Mat3) -> Mat3 {
        normalize_fundamental(&(self.tj.t.transpose() * f * self.ti.t))
    }

    /// Initial F' from the linear estimate in standardized coordinates.
    pub fn linear_start(&self) -> Result<Mat3> {
        let ui: Vec<Vec2> = self.ui.iter().map(|u| u.xy()).collect();
        let uj: Vec<Vec2> = self.uj.iter().map(|u| u.xy()).collect();
        fundamental_linear_raw(&ui, &uj, None).ok_or_else(|| {
            MvgError::degenerate(
                "the correspondences do not determine a fundamental matrix (the linear system is rank deficient)",
                "add correspondences off any dominant plane, or use a homography",
            )
        })
    }

    /// Covariance of pixel F (row-major 9-vector, unit-norm gauge) from that of F'.
    pub fn covariance_to_pixels(&self, f_std: &Mat3, cov: &DMatrix<f64>) -> SMatrix<f64, 9, 9> {
        let (tj, ti) = (&self.tj.t, &self.ti.t);
        // vec(Tjᵀ F' Ti)[a,b] = Σ_{c,d} Tj[c][a] F'[c][d] Ti[d][b].
        let m = SMatrix::<f64, 9, 9>::from_fn(|r, s| {
            let (a, b, c, d) = (r / 3, r % 3, s / 3, s % 3);
            tj[(c, a)] * ti[(d, b)]
        });
        let raw = tj.transpose() * f_std * ti;
        let norm = raw.norm();
        let fhat = SMatrix::<f64, 9, 1>::from_column_slice(&vec9(&(raw / norm)));
        let n = (SMatrix::<f64, 9, 9>::identity() - fhat * fhat.transpose()) / norm;
        let j = n * m;
        let c = SMatrix::<f64, 9, 9>::from_fn(|r, s| cov[(r, s)]);
        j * c * j.transpose()
    }
}

/// The epipolar constraint as an implicit model over standardized features
/// `x = (x_i, y_i, x_j, y_j)`: `c = x̃_jᵀ F x̃_i`, with the F parametrization of
/// [`super::manifold`].
pub(crate) struct EpipolarModel;

impl ImplicitModel<4, 1, 9> for EpipolarModel {
    type Model = Mat3;

    fn constraint(
        &self,
        f: &Mat3,
        x: &Vector4<f64>,
    ) -> (Vector1<f64>, Matrix1x4<f64>, SMatrix<f64, 1, 9>) {
        let pi = Vec3::new(x[0], x[1], 1.0);
        let pj = Vec3::new(x[2], x[3], 1.0);
        let fx = f * pi;
        let ftx = f.transpose() * pj;
        let a = Matrix1x4::new(ftx.x, ftx.y, fx.x, fx.y);
        let b = SMatrix::<f64, 1, 9>::from_fn(|_, k| pj[k / 3] * pi[k % 3]);
        (Vector1::new(pj.dot(&fx)), a, b)
    }

    fn model_constraints(&self, f: &Mat3) -> (Vec<f64>, DMatrix<f64>) {
        det_constraint(f)
    }

    fn gauge(&self, f: &Mat3) -> DMatrix<f64> {
        scale_gauge(f)
    }

    fn retract(&self, f: &Mat3, delta: &[f64]) -> Mat3 {
        retract(f, delta)
    }

    /// The Sampson residual `c / √(∇cᵀ Σ ∇c)` with its exact gradient in F.
    fn reduced_residual(
        &self,
        f: &Mat3,
        x: &Vector4<f64>,
        sigma: &Vector4<f64>,
        jac: Option<&mut SMatrix<f64, 1, 9>>,
    ) -> Option<Vector1<f64>> {
        let (var_i, var_j) = (sigma[0] * sigma[0], sigma[2] * sigma[2]);
        let ui = Vec3::new(x[0], x[1], 1.0);
        let uj = Vec3::new(x[2], x[3], 1.0);
        let fx = f * ui;
        let ftx = f.transpose() * uj;
        let c = uj.dot(&fx);
        let w = var_j * (fx.x * fx.x + fx.y * fx.y) + var_i * (ftx.x * ftx.x + ftx.y * ftx.y);
        if w <= 0.0 {
            if let Some(jac) = jac {
                jac.fill(0.0);
            }
            return Some(Vector1::zeros());
        }
        let sw = w.sqrt();
        if let Some(jac) = jac {
            for a in 0..3 {
                for b in 0..3 {
                    let dc = uj[a] * ui[b];
                    let mut dw = 0.0;
                    if a < 2 {
                        dw += 2.0 * var_j * fx[a] * ui[b];
                    }
                    if b < 2 {
                        dw += 2.0 * var_i * ftx[b] * uj[a];
                    }
                    jac[3 * a + b] = -(dc / sw - 0.5 * c * dw / (w * sw));
                }
            }
        }
        // Sign as in the generic reduced residual −L⁻¹c.
        Some(Vector1::new(-c / sw))
    }
}

/// Statistically optimal F from `n ≥ 8` correspondences `x_jᵀ F x_i = 0` (pixels).
///
/// Minimizes `Σ ρ(d_i²/σ²)` subject to `det F = 0`, with `d_i` the Sampson distance (reduced
/// method) or the exact distance of the observed pair from the nearest consistent pair
/// (direct method), by constrained Levenberg–Marquardt from the normalized 8-point estimate
/// (or `options.initial`). Under Gaussian noise and the squared loss this is the maximum
/// likelihood estimate; its ground-truth feature residual follows `χ²_7` whatever `n`.
///
/// Errors: bad shapes or non-finite input → invalid input; a rank-deficient configuration
/// (e.g. all points on a plane) → degenerate.
pub fn fundamental_optimal(
    xi: &[Vec2],
    xj: &[Vec2],
    options: &OptimalOptions,
) -> Result<OptimalFundamental> {
    options.solver.loss.validate()?;
    let data = StandardizedPairs::new(xi, xj, options.sigma_px, 8)?;
    let start = match &options.initial {
        Some(f) => {
            if f.iter().any(|v| !v.is_finite()) || f.norm() == 0.0 {
                return Err(MvgError::argument(
                    "initial",
                    "the initial F must be finite and non-zero",
                ));
            }
            data.to_standardized(f)
        }
        None => data.linear_start()?,
    };
    let fit = fit_implicit(
        &EpipolarModel,
        &data.observations(),
        start,
        options.method,
        &options.solver,
    );
    let corrected = fit.corrected.as_ref().map(|c| data.corrected_to_pixels(c));
    let (f_std, summary, residuals_sq, cov) =
        (fit.model, fit.summary, fit.residuals_sq, fit.covariance);
    let f = data.to_pixels(&f_std);
    let mut covariance = data.covariance_to_pixels(&f_std, &cov);
    // The pixel F may have been sign-flipped by the normalization; the covariance is even in F.
    covariance = (covariance + covariance.transpose()) * 0.5;
    Ok(OptimalFundamental {
        f,
        covariance,
        residuals_sq,
        corrected,
        summary,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::fundamental::fundamental_8point;
    use crate::estimate::gfr::{gfr_fundamental, trial, Geometry, Motion};
    use crate::geom::projective_distance;
    use crate::tensor::fundamental_from_cameras;

    fn options(method: OptimalMethod) -> OptimalOptions {
        OptimalOptions {
            method,
            ..Default::default()
        }
    }

    #[test]
    fn noise_free_data_give_the_true_f_and_exact_corrections() {
        let t = trial(2, Geometry::Strong, Motion::Lateral, 30, 0.0, 3).unwrap();
        let truth =
            fundamental_from_cameras(&t.cameras[0].projection(), &t.cameras[1].projection());
        for method in [OptimalMethod::Reduced, OptimalMethod::Direct] {
            let est = fundamental_optimal(&t.clean[0], &t.clean[1], &options(method)).unwrap();
            let d = projective_distance(est.f.as_slice(), truth.as_slice());
            assert!(d < 1e-9, "{method:?}: {d}");
            assert!(est.f.determinant().abs() < 1e-12);
        }
    }

    #[test]
    fn direct_method_returns_consistent_corrected_matches() {
        let t = trial(2, Geometry::Strong, Motion::Forward, 50, 1.0, 5).unwrap();
        let est =
            fundamental_optimal(&t.noisy[0], &t.noisy[1], &options(OptimalMethod::Direct)).unwrap();
        let (ci, cj) = est.corrected.as_ref().unwrap();
        let scale = est.f.norm();
        for k in 0..ci.len() {
            let c = crate::geom::hom(&cj[k]).dot(&(est.f * crate::geom::hom(&ci[k])));
            assert!(c.abs() < 1e-9 * scale * 1e6, "pair {k}: {c}");
            let moved =
                (ci[k] - t.noisy[0][k]).norm_squared() + (cj[k] - t.noisy[1][k]).norm_squared();
            assert!((moved - est.residuals_sq[k]).abs() < 1e-6 * (1.0 + moved));
        }
        assert!(est.summary.termination.converged(), "{:?}", est.summary);
        assert_eq!(est.summary.model_dof, 7);
    }

    #[test]
    fn covariance_has_rank_seven_and_matches_the_gauge() {
        let t = trial(2, Geometry::Strong, Motion::Lateral, 60, 1.0, 8).unwrap();
        let est = fundamental_optimal(&t.noisy[0], &t.noisy[1], &options(OptimalMethod::Reduced))
            .unwrap();
        let cov = est.covariance;
        // Null directions: F itself (scale gauge) and cof(F) (the linearized det F = 0).
        let f = SMatrix::<f64, 9, 1>::from_column_slice(&vec9(&est.f));
        let cof = SMatrix::<f64, 9, 1>::from_column_slice(&vec9(
            &super::super::manifold::cofactor(&est.f),
        ));
        let cof = cof / cof.norm();
        assert!((cov * f).norm() < 1e-9 * cov.norm(), "gauge direction");
        assert!(
            (cov * cof).norm() < 1e-9 * cov.norm(),
            "constraint direction"
        );
        // Positive definite on the 7-dimensional complement.
        let mut basis = nalgebra::SMatrix::<f64, 9, 9>::identity();
        basis.set_column(0, &f);
        basis.set_column(1, &cof);
        let q = basis.qr().q();
        let b = q.columns(2, 7).into_owned();
        let inner = b.transpose() * cov * b;
        assert!(inner.cholesky().is_some(), "rank 7");
    }

    /// Protocol J: mean GFR/7 near 1 for both optimal estimators on forward motion, where the
    /// normalized 8-point estimate is clearly worse.
    #[test]
    fn optimal_estimators_reach_the_chi2_floor() {
        let trials = 80;
        let mut sums = [0.0; 3];
        for seed in 0..trials {
            let t = trial(2, Geometry::Strong, Motion::Forward, 100, 1.0, 1000 + seed).unwrap();
            let lin = fundamental_8point(&t.noisy[0], &t.noisy[1]).unwrap();
            sums[0] += gfr_fundamental(&lin, &t.clean[0], &t.clean[1], 1.0);
            for (k, m) in [OptimalMethod::Reduced, OptimalMethod::Direct]
                .iter()
                .enumerate()
            {
                let est = fundamental_optimal(&t.noisy[0], &t.noisy[1], &options(*m)).unwrap();
                sums[k + 1] += gfr_fundamental(&est.f, &t.clean[0], &t.clean[1], 1.0);
            }
        }
        let means = sums.map(|s| s / (7.0 * trials as f64));
        assert!(
            means[1] > 0.8 && means[1] < 1.25,
            "reduced GFR/7 = {}",
            means[1]
        );
        assert!(
            means[2] > 0.8 && means[2] < 1.25,
            "direct GFR/7 = {}",
            means[2]
        );
        assert!(
            means[0] > 1.2 * means[2],
            "8-point {} vs direct {}",
            means[0],
            means[2]
        );
    }

    #[test]
    fn invalid_inputs_are_refused() {
        let p = vec![Vec2::new(1.0, 2.0); 9];
        let q = vec![Vec2::new(1.0, 2.0); 8];
        assert!(!fundamental_optimal(&p, &q, &OptimalOptions::default())
            .unwrap_err()
            .is_degenerate());
        let mut r = p.clone();
        r[3].x = f64::NAN;
        assert!(!fundamental_optimal(&p, &r, &OptimalOptions::default())
            .unwrap_err()
            .is_degenerate());
        let bad = OptimalOptions {
            sigma_px: 0.0,
            ..Default::default()
        };
        assert!(fundamental_optimal(&p, &p, &bad).is_err());
    }
}
