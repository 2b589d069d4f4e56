//! [`estimate_homography`]: the plane homography `x_j ≃ H x_i` by a chosen method.

use super::info::{extent, fraction, inlier_mask, FitInfo};
use super::options::{by_name, total_distribution, RobustEstimation, Validate};
use super::Estimate;
use crate::error::Result;
use crate::estimate::fundamental::OptimalOptions;
use crate::estimate::homography::{homography_dlt, homography_optimal};
use crate::estimate::pairs::check_sigma;
use crate::estimate::residuals::sampson_homography_sq;
use crate::estimate::robust::{ransac_homography, RobustOptions};
use crate::geom::{Mat3, Vec2};
use nalgebra::SMatrix;
use serde::Serialize;
use std::str::FromStr;

/// How [`estimate_homography`] estimates `H`, with the options of that method.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum HomographyMethod {
    /// The normalized direct linear transform (the default).
    #[default]
    Dlt,
    /// The statistically optimal fit (direct gold standard or reduced Sampson), with
    /// covariance.
    Optimal(OptimalOptions),
    /// LO-MSAC over 4-point samples, then the M-estimator refit.
    Robust(RobustEstimation<RobustOptions>),
}

impl HomographyMethod {
    /// The names [`FromStr`] accepts (any case), in the order of the variants.
    pub const NAMES: [&'static str; 3] = ["dlt", "optimal", "robust"];

    /// The method's name (one of [`HomographyMethod::NAMES`]).
    pub fn name(&self) -> &'static str {
        match self {
            HomographyMethod::Dlt => "dlt",
            HomographyMethod::Optimal(_) => "optimal",
            HomographyMethod::Robust(_) => "robust",
        }
    }

    /// Every method with its default options.
    fn defaults() -> [Self; 3] {
        [
            HomographyMethod::Dlt,
            HomographyMethod::Optimal(OptimalOptions::default()),
            HomographyMethod::Robust(RobustEstimation::default()),
        ]
    }

    /// Check the method's options for `n` correspondences ([`Validate`]).
    pub fn validate(&self, n: usize) -> Result<()> {
        match self {
            HomographyMethod::Dlt => Ok(()),
            HomographyMethod::Optimal(o) => o.validate(),
            HomographyMethod::Robust(r) => r.validate_for(n),
        }
    }
}

impl FromStr for HomographyMethod {
    type Err = crate::MvgError;

    /// The method named `name` (any case) with its default options.
    fn from_str(name: &str) -> Result<Self> {
        by_name(name, Self::defaults(), Self::name)
    }
}

/// What [`estimate_homography`] did and found beside `H`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HomographyInfo {
    /// The report common to every estimate.
    #[serde(flatten)]
    pub fit: FitInfo,
    /// First-order covariance of `H` as a row-major 9-vector in the returned gauge (rank 8),
    /// for the optimal method and the robust refit.
    #[serde(
        skip_serializing_if = "Option::is_none",
        serialize_with = "crate::estimate::serialize::optional_matrix"
    )]
    pub covariance: Option<SMatrix<f64, 9, 9>>,
    /// Corrected, exactly consistent pairs `(x̂_i, x̂_j)` in pixels (direct optimal fit).
    #[serde(
        skip_serializing_if = "Option::is_none",
        serialize_with = "crate::estimate::serialize::optional_point_pairs"
    )]
    pub corrected: Option<(Vec<Vec2>, Vec<Vec2>)>,
}

impl AsRef<FitInfo> for HomographyInfo {
    fn as_ref(&self) -> &FitInfo {
        &self.fit
    }
}

/// Plane homography `x_j ≃ H x_i` from pixel pairs with image noise `sigma_px` (px per
/// coordinate), by `method` ([`HomographyMethod`]). The robust method refits the consensus
/// by the optimal estimator under the total-distribution cost over all pairs
/// ([`super::RefineOptions`]) unless `refine` is `None`; the inlier mask is the refit's.
/// Unit Frobenius norm, `H[2][2] > 0`.
///
/// # Errors
/// [`crate::MvgError::InvalidInput`] for lists of different lengths, non-finite points, a bad
/// `sigma_px` or invalid options ([`HomographyMethod::validate`]);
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
    check_sigma(sigma_px)?;
    method.validate(xi.len())?;
    let mut info = HomographyInfo {
        fit: FitInfo::new(method.name(), xi.len()),
        covariance: None,
        corrected: None,
    };
    let sampson = |h: &Mat3| -> Vec<f64> {
        xi.iter()
            .zip(xj)
            .map(|(a, b)| sampson_homography_sq(h, a, b) / (sigma_px * sigma_px))
            .collect()
    };
    let mut run_optimal = |options: &OptimalOptions| -> Result<(Mat3, Vec<f64>)> {
        let opt = homography_optimal(xi, xj, sigma_px, options)?;
        info.covariance = Some(opt.covariance);
        info.corrected = opt.corrected;
        info.fit.set_summary(opt.summary);
        Ok((opt.h, opt.residuals_sq))
    };
    let (h, res) = match method {
        HomographyMethod::Dlt => {
            let h = homography_dlt(xi, xj)?;
            (h, sampson(&h))
        }
        HomographyMethod::Optimal(options) => run_optimal(options)?,
        HomographyMethod::Robust(options) => {
            let robust = ransac_homography(xi, xj, sigma_px, &options.search)?;
            let quantile = options.search.threshold_quantile;
            let (h, res, mask) = match &options.refine {
                Some(refine) => {
                    let loss = total_distribution(
                        2,
                        quantile,
                        sigma_px,
                        fraction(&robust.outcome.inliers),
                        extent(&[xi, xj]),
                    );
                    let (h, res) = run_optimal(&OptimalOptions {
                        method: refine.method,
                        solver: crate::optimize::SolverOptions {
                            loss,
                            ..refine.solver
                        },
                        initial: Some(robust.h),
                    })?;
                    let mask = inlier_mask(&res, 2, quantile);
                    (h, res, mask)
                }
                None => (robust.h, sampson(&robust.h), robust.outcome.inliers.clone()),
            };
            info.fit.set_inliers(mask);
            info.fit.set_search(robust.outcome);
            (h, res)
        }
    };
    info.fit.set_costs(&res, sigma_px);
    Ok(Estimate { model: h, info })
}
