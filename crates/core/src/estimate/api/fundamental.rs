//! [`estimate_fundamental`]: the fundamental matrix `x_jᵀ F x_i = 0` by a chosen method.

use super::info::{pair_errors, FitInfo};
use super::options::method_enum;
use super::Estimate;
use crate::error::Result;
use crate::estimate::fundamental::{
    fundamental_7point, fundamental_8point, fundamental_optimal, OptimalOptions,
};
use crate::estimate::residuals::sampson_fundamental_sq;
use crate::estimate::robust::{
    robust_fit, FundamentalAdapter, RobustEstimation, RobustFundamentalOptions, TwoViewDegeneracy,
};
use crate::geom::{Mat3, Vec2};
use serde::Serialize;

method_enum! {
    /// How [`estimate_fundamental`] estimates `F`, with the options of that method.
    #[derive(Debug, Clone, PartialEq, Default)]
    pub enum FundamentalMethod {
        /// The 7-point algorithm on exactly 7 pairs: the model is the first real root,
        /// [`FitInfo::roots`] holds all (1 or 3).
        SevenPoint = "7point",
        /// The normalized 8-point algorithm with rank-2 projection (the default).
        #[default]
        EightPoint = "8point",
        /// The statistically optimal fit (direct gold standard or reduced Sampson), with
        /// covariance.
        Optimal(OptimalOptions) = "optimal",
        /// LO-MSAC with DEGENSAC, GRIC and the parallax gate, then the M-estimator refit.
        Robust(RobustEstimation<RobustFundamentalOptions>) = "robust",
    }
}

/// What [`estimate_fundamental`] did and found beside `F`.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct FundamentalInfo {
    /// The report of the fit (its errors: the Sampson distances of the pairs from `F`, exact
    /// for the direct fits).
    #[serde(flatten)]
    pub fit: FitInfo,
    /// H-versus-F model selection and the parallax gate (robust method).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub degeneracy: Option<TwoViewDegeneracy>,
}

impl AsRef<FitInfo> for FundamentalInfo {
    fn as_ref(&self) -> &FitInfo {
        &self.fit
    }
}

/// Fundamental matrix `x_jᵀ F x_i = 0` from pixel pairs `xi[k] ↔ xj[k]` with image noise
/// `sigma_px` (px per coordinate, both images: it scales the costs, the covariance and the
/// robust threshold), by `method` ([`FundamentalMethod`]).
///
/// The robust method runs the shared robust path ([`robust_fit`] with the
/// [`FundamentalAdapter`]): [`crate::estimate::robust::ransac_fundamental`] at `sigma_px` and
/// again at the noise level of its consensus, then, unless `refine` is `None`, the refit of the
/// consensus model by the optimal estimator under the total-distribution cost
/// ([`crate::estimate::RefineOptions`]) over every correspondence the parallax gate kept,
/// gating the refit's inliers again while that rejects more; the returned inlier mask is that
/// of the refit, [`FitInfo::consensus_sigma_px`] the noise level used.
///
/// `F` is scaled to unit Frobenius norm with its largest-magnitude entry positive.
///
/// # Errors
/// [`crate::MvgError::InvalidInput`] for lists of different lengths, non-finite points, a
/// `sigma_px` that is not finite and positive, or invalid options
/// ([`crate::estimate::EstimationMethod::validate`]); [`crate::MvgError::Degenerate`] when the
/// pairs do not determine `F` (too few, all on a plane, no consensus).
///
/// # Examples
/// ```
/// use mvg::estimate::{estimate_fundamental, FundamentalMethod};
/// use mvg::synth::protocol_j::{trial, Geometry, Motion};
///
/// let t = trial(2, Geometry::Strong, Motion::Lateral, 30, 0.5, 1)?;
/// let method: FundamentalMethod = "optimal".parse()?;
/// let est = estimate_fundamental(&t.noisy[0], &t.noisy[1], 0.5, &method)?;
/// assert_eq!(est.info.fit.method, "optimal");
/// assert!(est.info.fit.covariance.is_some());
/// assert!((est.model.norm() - 1.0).abs() < 1e-12);
/// # Ok::<(), mvg::MvgError>(())
/// ```
pub fn estimate_fundamental(
    xi: &[Vec2],
    xj: &[Vec2],
    sigma_px: f64,
    method: &FundamentalMethod,
) -> Result<Estimate<Mat3, FundamentalInfo>> {
    let mut info = FundamentalInfo {
        fit: FitInfo::checked(method, xi.len(), sigma_px)?,
        ..FundamentalInfo::default()
    };
    let sampson = |f: &Mat3| pair_errors(xi, xj, sigma_px, |a, b| sampson_fundamental_sq(f, a, b));
    let (f, res) = match method {
        FundamentalMethod::SevenPoint => {
            info.fit.roots = fundamental_7point(xi, xj)?;
            let f = info.fit.roots[0];
            (f, sampson(&f))
        }
        FundamentalMethod::EightPoint => {
            let f = fundamental_8point(xi, xj)?;
            (f, sampson(&f))
        }
        FundamentalMethod::Optimal(options) => {
            let opt = fundamental_optimal(xi, xj, sigma_px, options)?;
            info.fit
                .set_optimal(opt.summary, &opt.covariance, opt.corrected);
            (opt.f, opt.residuals_sq)
        }
        FundamentalMethod::Robust(options) => {
            let fit = robust_fit(&FundamentalAdapter { xi, xj }, sigma_px, options)?;
            let degeneracy = fit.report.degeneracy.clone();
            if degeneracy.dominant_plane {
                info.fit.warnings.push(degeneracy.note.clone());
            }
            if let Some(opt) = &fit.fit {
                info.fit
                    .set_optimal(opt.summary.clone(), &opt.covariance, opt.corrected.clone());
            }
            info.fit.set_robust(&fit);
            info.degeneracy = Some(degeneracy);
            return Ok(Estimate {
                model: fit.model,
                info,
            });
        }
    };
    info.fit.set_costs(&res, sigma_px);
    Ok(Estimate { model: f, info })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::EstimationMethod;

    #[test]
    fn every_name_parses_to_its_method() {
        for &name in FundamentalMethod::NAMES {
            assert_eq!(name.parse::<FundamentalMethod>().unwrap().name(), name);
            let upper = name.to_uppercase().parse::<FundamentalMethod>().unwrap();
            assert_eq!(upper.name(), name);
        }
        let err = "9point".parse::<FundamentalMethod>().unwrap_err();
        assert!(
            err.to_string().contains("7point, 8point, optimal, robust"),
            "{err}"
        );
    }
}
