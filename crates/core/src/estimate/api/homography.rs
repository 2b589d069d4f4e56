//! [`estimate_homography`]: the plane homography `x_j ≃ H x_i` by a chosen method.

use super::info::{pair_errors, FitInfo};
use super::options::method_enum;
use super::Estimate;
use crate::error::Result;
use crate::estimate::fundamental::OptimalOptions;
use crate::estimate::homography::{homography_dlt, homography_optimal};
use crate::estimate::residuals::sampson_homography_sq;
use crate::estimate::robust::{robust_fit, HomographyAdapter, RobustEstimation, RobustOptions};
use crate::geom::{Mat3, Vec2};
use serde::Serialize;

method_enum! {
    /// How [`estimate_homography`] estimates `H`, with the options of that method.
    #[derive(Debug, Clone, PartialEq, Default)]
    pub enum HomographyMethod {
        /// The normalized direct linear transform (the default).
        #[default]
        Dlt = "dlt",
        /// The statistically optimal fit (direct gold standard or reduced Sampson), with
        /// covariance.
        Optimal(OptimalOptions) = "optimal",
        /// LO-MSAC over 4-point samples, then the M-estimator refit.
        Robust(RobustEstimation<RobustOptions>) = "robust",
    }
}

/// What [`estimate_homography`] did and found beside `H`.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct HomographyInfo {
    /// The report of the fit (its errors: the Sampson distances of the pairs from `H`, exact
    /// for the direct fits); nothing else is particular to a homography.
    #[serde(flatten)]
    pub fit: FitInfo,
}

impl AsRef<FitInfo> for HomographyInfo {
    fn as_ref(&self) -> &FitInfo {
        &self.fit
    }
}

/// Plane homography `x_j ≃ H x_i` from pixel pairs with image noise `sigma_px` (px per
/// coordinate), by `method` ([`HomographyMethod`]). The robust method runs the shared robust
/// path ([`robust_fit`] with the [`HomographyAdapter`]): the search, then, unless `refine` is
/// `None`, the refit of the consensus by the optimal estimator under the total-distribution
/// cost over all pairs ([`super::RefineOptions`]); the inlier mask is the refit's.
/// Unit Frobenius norm, `H[2][2] > 0`.
///
/// # Errors
/// [`crate::MvgError::InvalidInput`] for lists of different lengths, non-finite points, a bad
/// `sigma_px` or invalid options ([`crate::estimate::EstimationMethod::validate`]);
/// [`crate::MvgError::Degenerate`] for collinear points or no consensus.
///
/// # Examples
/// ```
/// use mvg::estimate::{estimate_homography, HomographyMethod};
/// use mvg::synth::protocol_j::{trial, Geometry, Motion};
///
/// let t = trial(2, Geometry::Planar, Motion::Lateral, 20, 0.0, 2)?;
/// let est = estimate_homography(&t.noisy[0], &t.noisy[1], 1.0, &HomographyMethod::Dlt)?;
/// assert!(est.info.fit.rms_px < 1e-6);
/// assert!(est.model[(2, 2)] > 0.0);
/// # Ok::<(), mvg::MvgError>(())
/// ```
pub fn estimate_homography(
    xi: &[Vec2],
    xj: &[Vec2],
    sigma_px: f64,
    method: &HomographyMethod,
) -> Result<Estimate<Mat3, HomographyInfo>> {
    let mut info = HomographyInfo {
        fit: FitInfo::checked(method, xi.len(), sigma_px)?,
    };
    let (h, res) = match method {
        HomographyMethod::Dlt => {
            let h = homography_dlt(xi, xj)?;
            (
                h,
                pair_errors(xi, xj, sigma_px, |a, b| sampson_homography_sq(&h, a, b)),
            )
        }
        HomographyMethod::Optimal(options) => {
            let opt = homography_optimal(xi, xj, sigma_px, options)?;
            info.fit
                .set_optimal(opt.summary, &opt.covariance, opt.corrected);
            (opt.h, opt.residuals_sq)
        }
        HomographyMethod::Robust(options) => {
            let fit = robust_fit(&HomographyAdapter { xi, xj }, sigma_px, options)?;
            if let Some(opt) = &fit.fit {
                info.fit
                    .set_optimal(opt.summary.clone(), &opt.covariance, opt.corrected.clone());
            }
            info.fit.set_robust(&fit);
            return Ok(Estimate {
                model: fit.model,
                info,
            });
        }
    };
    info.fit.set_costs(&res, sigma_px);
    Ok(Estimate { model: h, info })
}
