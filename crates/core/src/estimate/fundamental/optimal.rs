//! Statistically optimal estimation of F with `det F = 0` (Triggs, SMILE'98, §2 and §3.2): the reduced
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
use super::plane_parallax::{dominant_plane, plane_parallax_raw};
use crate::error::{MvgError, Result};
use crate::estimate::pairs::StandardizedPairs;
use crate::geom::{Mat3, Vec2, Vec3};
use crate::optimize::{fit_implicit, ImplicitModel, SolverOptions, Summary};
use nalgebra::{DMatrix, Matrix1x4, SMatrix, Vector1, Vector4};

pub use crate::optimize::OptimalMethod;

/// Options of the optimal two-view estimators ([`fundamental_optimal`],
/// [`crate::estimate::homography::homography_optimal`]). The image noise σ is not among them:
/// it comes with the data.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OptimalOptions {
    /// Reduced or direct. Default direct.
    pub method: OptimalMethod,
    /// Search control and robust kernel.
    pub solver: SolverOptions,
    /// Starting point (pixels); default: the normalized linear estimate (8-point for F, DLT
    /// for H).
    pub initial: Option<Mat3>,
}

impl OptimalOptions {
    /// Check the options as a whole.
    ///
    /// Errors ([`MvgError::InvalidInput`], naming the option): an invalid solver (a bad loss,
    /// no iteration allowed, a negative or non-finite tolerance or damping), or an `initial`
    /// model that is not finite or is zero.
    pub fn validate(&self) -> Result<()> {
        self.solver.validate()?;
        match &self.initial {
            Some(m) if m.iter().any(|v| !v.is_finite()) || m.norm() == 0.0 => Err(
                MvgError::argument("initial", "the initial model must be finite and non-zero"),
            ),
            _ => Ok(()),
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
        // vec_r(Tjᵀ F' Ti) = (Tjᵀ ⊗ Tiᵀ) vec_r(F').
        let m = tj.transpose().kronecker(&ti.transpose());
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
            // Row-major gradients in F: ∂c = x_j ⊗ x_i, ∂w = 2σ_j² (F x_i)₁₂ ⊗ x_i
            // + 2σ_i² x_j ⊗ (Fᵀ x_j)₁₂ (the third components do not enter w).
            let (fx2, ftx2) = (Vec3::new(fx.x, fx.y, 0.0), Vec3::new(ftx.x, ftx.y, 0.0));
            let dc = uj.kronecker(&ui);
            let dw = fx2.kronecker(&ui) * (2.0 * var_j) + uj.kronecker(&ftx2) * (2.0 * var_i);
            let g = -(dc / sw - dw * (0.5 * c / (w * sw)));
            jac.copy_from_slice(g.as_slice());
        }
        // Sign as in the generic reduced residual −L⁻¹c.
        Some(Vector1::new(-c / sw))
    }
}

/// Largest mean excess `(χ²_H − χ²_F)/n` of the dominant-plane homography over the fitted F
/// at which [`fundamental_optimal`] also searches from the plane-plus-parallax start.
///
/// For exactly planar data the excess is about 1 per pair (`χ²_H` has `2n − 8` degrees of
/// freedom, `χ²_F` has `n − 7`); it grows with the parallax, roughly as `1 + ‖parallax‖²/2σ²`
/// on average. Measured on the protocol-J scenes (σ = 1 px unless noted, 10–20 trials per
/// setting): weak geometry (1 % relief) gives 0.9–2.2, and at forward motion the fit from the
/// 8-point start ends above the fit from the true F in 5 of 20 trials at n = 50 and 18 of 20
/// at n = 1000; the same scene at σ = 0.2 px (excess 2.3–6) still failed in 3 of 20 (n = 50)
/// and 1 of 20 (n = 1000), at σ = 0.1 px (excess 9–21) never. Strong geometry gives at least
/// 17 from n = 50 on (forward motion: the parallax is weakest near the epipole) and 100–160
/// sideways; with 9 or 20 pairs the statistic scatters and the test fires on 7 % resp. 1 % of
/// the strong forward scenes (200 trials), where the second search can only lower the cost.
pub(crate) const NEAR_PLANAR_EXCESS: f64 = 10.0;

/// Largest angle (degrees, between standardized epipoles) at which the plane-plus-parallax
/// start counts as lying in the basin of the fit already made, so that a second search would
/// only return to it. Measured on the protocol-J weak scenes (30 trials each, forward and
/// lateral motion, n = 20, 100, 1000): whenever the second search did not lower the cost the
/// start was within 1.1° of the fitted epipole (bar one trial at 11.5°); whenever it did, the
/// start was at least 7.6° away.
pub(crate) const SAME_BASIN_DEG: f64 = 3.0;

/// The epipole `e_j` of a rank-2 F (`Fᵀ e_j = 0`), unit norm, from its SVD.
fn left_epipole(f: &Mat3) -> Option<Vec3> {
    let svd = f.svd(true, false);
    let u = svd.u?;
    Some(u.column(svd.singular_values.imin()).into_owned())
}

/// The plane-plus-parallax start (standardized F) when the data are near-planar — the
/// dominant-plane homography explains them almost as well as the fitted F, by the mean χ²
/// excess of [`NEAR_PLANAR_EXCESS`] — and the start's epipole is more than
/// [`SAME_BASIN_DEG`] from that of `fitted`; otherwise `None`. `fitted` and `residuals_sq`
/// are the fit from the 8-point start (standardized) and its squared normalized errors.
fn near_planar_start(
    data: &StandardizedPairs,
    fitted: &Mat3,
    residuals_sq: &[f64],
) -> Option<Mat3> {
    let plane = dominant_plane(&data.ui, &data.uj, data.var_i, data.var_j)?;
    let chi2_f: f64 = residuals_sq.iter().sum();
    let excess = (plane.cost - chi2_f) / data.ui.len() as f64;
    if excess.is_nan() || excess > NEAR_PLANAR_EXCESS {
        return None;
    }
    let start = plane_parallax_raw(&plane, &data.ui, &data.uj, data.var_i, data.var_j)?;
    let (e0, e1) = (left_epipole(fitted)?, left_epipole(&start)?);
    let cos = e0.dot(&e1).abs() / (e0.norm() * e1.norm());
    (cos < SAME_BASIN_DEG.to_radians().cos()).then_some(start)
}

/// Statistically optimal F from `n ≥ 8` correspondences `x_jᵀ F x_i = 0` (pixels) with
/// image noise `sigma_px` (px per coordinate, both images), which scales the covariance and
/// the χ² costs (and, under a robust loss, where the kernel acts).
///
/// Minimizes `Σ ρ(d_i²/σ²)` subject to `det F = 0`, with `d_i` the Sampson distance (reduced
/// method) or the exact distance of the observed pair from the nearest consistent pair
/// (direct method), by constrained Levenberg–Marquardt. Under Gaussian noise and the squared
/// loss this is the maximum likelihood estimate; in the linear regime its ground-truth feature
/// residual follows `χ²_7` whatever `n`.
///
/// Starting points: `options.initial` when given (the only start). Otherwise the normalized
/// 8-point estimate, and — when the data are near-planar (the dominant-plane homography's χ²
/// exceeds that of the fit by at most 10 per pair, `NEAR_PLANAR_EXCESS`) — also the
/// plane-plus-parallax estimate ([`super::fundamental_plane_parallax`], a global search over
/// the epipole), whose fit is kept when its final cost is lower; that second search is skipped
/// when the start's epipole is within 3° of the first fit's (the same basin). On near-planar data the
/// epipole's cost profile has several basins and the 8-point start often lies in a wrong one.
/// The returned summary is that of the kept fit.
///
/// Precondition: valid options ([`OptimalOptions::validate`], checked by
/// [`crate::estimate::estimate_fundamental`]).
///
/// Errors: bad shapes, non-finite input or a bad σ → invalid input; a rank-deficient
/// configuration (e.g. all points on a plane) → degenerate.
pub fn fundamental_optimal(
    xi: &[Vec2],
    xj: &[Vec2],
    sigma_px: f64,
    options: &OptimalOptions,
) -> Result<OptimalFundamental> {
    let data = StandardizedPairs::new(xi, xj, sigma_px, 8)?;
    let start = match &options.initial {
        Some(f) => data.to_standardized(f),
        None => data.linear_start()?,
    };
    let observations = data.observations();
    let mut fit = fit_implicit(
        &EpipolarModel,
        &observations,
        start,
        options.method,
        &options.solver,
    );
    if options.initial.is_none() {
        if let Some(f0) = near_planar_start(&data, &fit.model, &fit.residuals_sq) {
            let second = fit_implicit(
                &EpipolarModel,
                &observations,
                f0,
                options.method,
                &options.solver,
            );
            if second.summary.final_cost < fit.summary.final_cost {
                fit = second;
            }
        }
    }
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
    use crate::estimate::robust::chi2_quantile;
    use crate::geom::projective_distance;
    use crate::metrics::gfr_fundamental;
    use crate::synth::protocol_j::{trial, Geometry, Motion};
    use crate::tensor::fundamental_from_cameras;
    use crate::testing::{assert_count_failing, assert_median_in, assert_per_trial, median};

    /// The optimal F of a trial's noisy pairs (σ = 1 px) by `method`.
    fn fit_noisy(t: &crate::synth::protocol_j::Trial, method: OptimalMethod) -> OptimalFundamental {
        fundamental_optimal(&t.noisy[0], &t.noisy[1], 1.0, &options(method)).unwrap()
    }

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
            let est = fundamental_optimal(&t.clean[0], &t.clean[1], 1.0, &options(method)).unwrap();
            let d = projective_distance(est.f.as_slice(), truth.as_slice());
            assert!(d < 1e-9, "{method:?}: {d}");
            assert!(est.f.determinant().abs() < 1e-12);
        }
    }

    #[test]
    fn direct_method_returns_consistent_corrected_matches() {
        let t = trial(2, Geometry::Strong, Motion::Forward, 50, 1.0, 5).unwrap();
        let est = fit_noisy(&t, OptimalMethod::Direct);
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
        let est = fit_noisy(&t, OptimalMethod::Reduced);
        let cov = est.covariance;
        // Null directions: F itself (scale gauge) and cof(F) (the linearized det F = 0).
        let f = SMatrix::<f64, 9, 1>::from_column_slice(&vec9(&est.f));
        let cof = SMatrix::<f64, 9, 1>::from_column_slice(&vec9(
            &crate::estimate::residuals::cofactor(&est.f),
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

    /// Protocol J on forward motion: an ML estimate's GFR is χ²₇, so each trial of both optimal
    /// estimators stays below its 0.999 quantile (one of 80 may exceed it) and the median of
    /// GFR/7 is near χ²₇'s 0.91; the normalized 8-point estimate is clearly worse (its median
    /// at least 1.2 times the direct one's).
    #[test]
    fn optimal_estimators_reach_the_chi2_floor() {
        let trials = 80;
        let mut gfr = [vec![], vec![], vec![]];
        for seed in 0..trials {
            let t = trial(2, Geometry::Strong, Motion::Forward, 100, 1.0, 1000 + seed).unwrap();
            let lin = fundamental_8point(&t.noisy[0], &t.noisy[1]).unwrap();
            gfr[0].push(gfr_fundamental(&lin, &t.clean[0], &t.clean[1], 1.0));
            for (k, m) in [OptimalMethod::Reduced, OptimalMethod::Direct]
                .iter()
                .enumerate()
            {
                let est = fit_noisy(&t, *m);
                gfr[k + 1].push(gfr_fundamental(&est.f, &t.clean[0], &t.clean[1], 1.0));
            }
        }
        for (g, name) in gfr[1..].iter().zip(["reduced", "direct"]) {
            assert_per_trial(g, chi2_quantile(7, 0.999), 1, &format!("{name}: GFR"));
            let per_dof: Vec<f64> = g.iter().map(|v| v / 7.0).collect();
            assert_median_in(&per_dof, 0.7, 1.2, &format!("{name}: GFR/7"));
        }
        let (eight, direct) = (median(&gfr[0]), median(&gfr[2]));
        assert!(
            eight > 1.2 * direct,
            "median GFR: 8-point {eight} vs direct {direct}"
        );
    }

    /// Protocol J on weak geometry (1 % relief, forward motion, n = 1000), 50 scenes: the
    /// estimate reaches the fit from the true F (its cost at most 1e-6 relative above that
    /// fit's; measured: 3 of these 50 trials miss, 4 may) and stays out of the breakdown tail
    /// (each trial's GFR below 10 ν = 70; 4 of 50 may exceed it — at this weak geometry even
    /// the ML estimate is not χ²₇-distributed), and never costs more than the fit from the
    /// 8-point start alone — which on such scenes regularly ends in a wrong basin of the
    /// epipole (measured: GFR/7 of 12–14, its cost 24–83 above the fit from the true F).
    #[test]
    fn weak_geometry_reaches_the_fit_from_the_true_f() {
        let (mut reached, mut no_worse, mut gfr) = (vec![], vec![], vec![]);
        for seed in 0..50 {
            let t = trial(2, Geometry::Weak, Motion::Forward, 1000, 1.0, 2300 + seed).unwrap();
            let truth =
                fundamental_from_cameras(&t.cameras[0].projection(), &t.cameras[1].projection());
            let opts = options(OptimalMethod::Direct);
            let from = |initial: Mat3| {
                let o = OptimalOptions {
                    initial: Some(initial),
                    ..opts
                };
                fundamental_optimal(&t.noisy[0], &t.noisy[1], 1.0, &o).unwrap()
            };
            let est = fundamental_optimal(&t.noisy[0], &t.noisy[1], 1.0, &opts).unwrap();
            let from_truth = from(truth);
            let single = from(fundamental_8point(&t.noisy[0], &t.noisy[1]).unwrap());
            let cost = est.summary.final_cost;
            reached.push(cost <= from_truth.summary.final_cost * (1.0 + 1e-6));
            no_worse.push(cost <= single.summary.final_cost * (1.0 + 1e-6));
            gfr.push(gfr_fundamental(&est.f, &t.clean[0], &t.clean[1], 1.0));
        }
        assert_count_failing(
            &reached,
            4,
            "weak geometry: cost of the fit from the true F",
        );
        assert_count_failing(
            &no_worse,
            0,
            "weak geometry: no worse than the 8-point start",
        );
        assert_per_trial(&gfr, 70.0, 4, "weak geometry: GFR below 10ν");
    }

    /// On strong geometry the near-planarity test does not fire (the excess is far above the
    /// threshold): the estimate is the fit from the 8-point start.
    #[test]
    fn strong_geometry_keeps_the_single_start() {
        for (motion, n, seed) in [(Motion::Forward, 50, 3), (Motion::Lateral, 200, 4)] {
            let t = trial(2, Geometry::Strong, motion, n, 1.0, seed).unwrap();
            let data = StandardizedPairs::new(&t.noisy[0], &t.noisy[1], 1.0, 8).unwrap();
            let est = fit_noisy(&t, OptimalMethod::Direct);
            let plane = dominant_plane(&data.ui, &data.uj, data.var_i, data.var_j).unwrap();
            let excess = (plane.cost - est.residuals_sq.iter().sum::<f64>()) / n as f64;
            assert!(
                excess > 2.0 * NEAR_PLANAR_EXCESS,
                "{motion:?}: excess {excess}"
            );
            let start = data.to_pixels(&data.linear_start().unwrap());
            let single = fundamental_optimal(
                &t.noisy[0],
                &t.noisy[1],
                1.0,
                &OptimalOptions {
                    initial: Some(start),
                    ..options(OptimalMethod::Direct)
                },
            )
            .unwrap();
            let d = projective_distance(est.f.as_slice(), single.f.as_slice());
            assert!(d < 1e-10, "{motion:?}: {d}");
        }
    }

    #[test]
    fn invalid_inputs_are_refused() {
        let t = trial(2, Geometry::Strong, Motion::Lateral, 20, 1.0, 1).unwrap();
        let (xi, xj) = (&t.noisy[0], &t.noisy[1]);
        let opts = OptimalOptions::default();
        let invalid = |r: Result<OptimalFundamental>, names: &str| match r {
            Err(e @ MvgError::InvalidInput { .. }) => {
                assert!(e.to_string().contains(names), "{e}")
            }
            other => panic!("expected invalid input naming {names}: {other:?}"),
        };
        assert!(fundamental_optimal(xi, xj, 1.0, &opts).is_ok());
        invalid(fundamental_optimal(xi, &xj[..19], 1.0, &opts), "");
        let mut r = xj.clone();
        r[3].x = f64::NAN;
        invalid(fundamental_optimal(xi, &r, 1.0, &opts), "");
        invalid(fundamental_optimal(xi, xj, 0.0, &opts), "sigma");
    }
}
