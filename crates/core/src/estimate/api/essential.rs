//! [`estimate_essential`]: the essential matrix `E = [t]× R` of calibrated cameras by a chosen
//! method.

use super::info::{pair_errors, FitInfo};
use super::options::{method_enum, Validate};
use super::Estimate;
use crate::error::{MvgError, Result};
use crate::estimate::essential::{
    calibrated_points, essential_5point, essential_8point, essential_optimal, pose_from_essential,
    ransac_essential, EssentialOptions, RelativePose,
};
use crate::estimate::residuals::sampson_fundamental_sq;
use crate::estimate::robust::{robust_fit, EssentialAdapter, RobustEstimation, RobustOptions};
use crate::geom::{Mat3, Vec2};
use serde::Serialize;

/// Options of the optimal essential matrix: the refinement on the manifold, and the robust
/// 5-point search that gives one of its two starts.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct OptimalEssentialOptions {
    /// The refinement (reduced or direct, solver and loss).
    pub refine: EssentialOptions,
    /// The 5-point LO-MSAC whose pose is the second start (the first is the 8-point one).
    pub start: RobustOptions,
}

impl Validate for OptimalEssentialOptions {
    fn validate_for(&self, n: usize) -> Result<()> {
        self.refine.validate()?;
        self.start.validate(n)
    }
}

method_enum! {
    /// How [`estimate_essential`] estimates `E`, with the options of that method.
    #[derive(Debug, Clone, PartialEq, Default)]
    pub enum EssentialMethod {
        /// The 5-point solver on exactly 5 pairs: the model is the first root,
        /// [`FitInfo::roots`] holds all.
        FivePoint = "5point",
        /// The linear 8-point fit with singular-value projection (the default).
        #[default]
        EightPoint = "8point",
        /// Refinement on the essential manifold from the better-fitting of the 8-point
        /// solution and the 5-point LO-MSAC solution (the 8-point start is ill-conditioned on
        /// near-planar scenes, where the 5-point search, exact for planes, is not), with
        /// covariance of the 5 pose parameters.
        Optimal(OptimalEssentialOptions) = "optimal",
        /// 5-point LO-MSAC, then the M-estimator refit on the manifold.
        Robust(RobustEstimation<RobustOptions>) = "robust",
    }
}

/// What [`estimate_essential`] did and found beside `E`.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct EssentialInfo {
    /// The report of the fit (its errors: the pixel distances of the pairs from
    /// `F = K_j⁻ᵀ E K_i⁻¹`; its roots are calibrated, its covariance that of the pose).
    #[serde(flatten)]
    pub fit: FitInfo,
    /// The relative pose chosen by cheirality (serialized as `R` and `t`).
    #[serde(flatten)]
    pub pose: Option<RelativePose>,
}

impl AsRef<FitInfo> for EssentialInfo {
    fn as_ref(&self) -> &FitInfo {
        &self.fit
    }
}

/// Essential matrix of cameras with intrinsics `k_i`, `k_j` from pixel pairs with image noise
/// `sigma_px` (px per coordinate), by `method` ([`EssentialMethod`]).
///
/// `E = [t]× R` with `X_j = R X_i + t`, `x̂_jᵀ E x̂_i = 0` (`x̂ = K⁻¹ x`), unit Frobenius norm;
/// the pose chosen by cheirality is in [`EssentialInfo::pose`]. Costs are the pixel Sampson
/// errors of `F = K_j⁻ᵀ E K_i⁻¹` for the closed-form and unrefined robust methods.
///
/// # Errors
/// [`MvgError::InvalidInput`] for bad points or intrinsics, a bad `sigma_px` or invalid options
/// ([`crate::estimate::EstimationMethod::validate`]); [`MvgError::Degenerate`] when the pairs admit
/// no essential matrix or no consensus.
///
/// # Examples
/// ```
/// use mvg::estimate::{estimate_essential, EssentialMethod};
/// use mvg::synth::protocol_j::{trial, Geometry, Motion};
///
/// let t = trial(2, Geometry::Strong, Motion::Lateral, 20, 0.0, 3)?;
/// let k = t.cameras[0].k;
/// let est = estimate_essential(&t.noisy[0], &t.noisy[1], &k, &k, 1.0, &EssentialMethod::EightPoint)?;
/// let pose = est.info.pose.expect("a pose by cheirality");
/// assert!((pose.r.determinant() - 1.0).abs() < 1e-9);
/// # Ok::<(), mvg::MvgError>(())
/// ```
pub fn estimate_essential(
    xi: &[Vec2],
    xj: &[Vec2],
    k_i: &Mat3,
    k_j: &Mat3,
    sigma_px: f64,
    method: &EssentialMethod,
) -> Result<Estimate<Mat3, EssentialInfo>> {
    let mut info = EssentialInfo {
        fit: FitInfo::checked(method, xi.len(), sigma_px)?,
        ..EssentialInfo::default()
    };
    let ci = calibrated_points(k_i, xi)?;
    let cj = calibrated_points(k_j, xj)?;
    let (ki_inv, kj_inv) = (
        k_i.try_inverse().unwrap_or_else(Mat3::identity),
        k_j.try_inverse().unwrap_or_else(Mat3::identity),
    );
    let sampson = |e: &Mat3| {
        let f = kj_inv.transpose() * e * ki_inv;
        pair_errors(xi, xj, sigma_px, |a, b| sampson_fundamental_sq(&f, a, b))
    };
    let (e, pose, res) = match method {
        EssentialMethod::FivePoint => {
            let roots = essential_5point(&ci, &cj)?;
            let e = *roots.first().ok_or_else(|| {
                MvgError::degenerate(
                    "the five correspondences admit no essential matrix",
                    "check the correspondences and intrinsics, or use more points",
                )
            })?;
            info.fit.roots = roots;
            let pose = pose_from_essential(&e, &ci, &cj).ok().map(|p| p.0);
            (e, pose, sampson(&e))
        }
        EssentialMethod::EightPoint => {
            let e = essential_8point(&ci, &cj)?;
            let pose = pose_from_essential(&e, &ci, &cj)?.0;
            (e, Some(pose), sampson(&e))
        }
        EssentialMethod::Optimal(options) => {
            let linear = essential_8point(&ci, &cj)
                .and_then(|e| pose_from_essential(&e, &ci, &cj))
                .map(|(p, _)| p);
            let minimal =
                ransac_essential(xi, xj, k_i, k_j, sigma_px, &options.start).map(|r| r.pose);
            let cost = |p: &RelativePose| sampson(&p.essential()).iter().sum::<f64>();
            // The better-fitting start; without one, the 8-point error when it had its
            // 8 pairs, the search's otherwise.
            let start = match (linear, minimal) {
                (Ok(a), Ok(b)) if cost(&b) < cost(&a) => b,
                (Ok(a), _) => a,
                (Err(_), Ok(b)) => b,
                (Err(e), Err(m)) => return Err(if ci.len() >= 8 { e } else { m }),
            };
            let opt = essential_optimal(xi, xj, k_i, k_j, &start, sigma_px, &options.refine)?;
            info.fit
                .set_optimal(opt.summary, &opt.covariance, opt.corrected);
            (
                opt.pose.essential().normalize(),
                Some(opt.pose),
                opt.residuals_sq,
            )
        }
        EssentialMethod::Robust(options) => {
            let adapter = EssentialAdapter { xi, xj, k_i, k_j };
            let fit = robust_fit(&adapter, sigma_px, options)?;
            if let Some(opt) = &fit.fit {
                info.fit
                    .set_optimal(opt.summary.clone(), &opt.covariance, opt.corrected.clone());
            }
            info.fit.set_robust(&fit);
            info.pose = Some(fit.model);
            return Ok(Estimate {
                model: fit.model.essential().normalize(),
                info,
            });
        }
    };
    info.fit.set_costs(&res, sigma_px);
    info.pose = pose;
    Ok(Estimate { model: e, info })
}
