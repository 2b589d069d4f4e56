//! [`estimate_trifocal`]: the trifocal tensor of three views by a chosen method.

use super::info::FitInfo;
use super::options::{method_enum, validate_refit_solver};
use super::Estimate;
use crate::error::Result;
use crate::estimate::pairs::{check_finite, check_triples};
use crate::estimate::robust::{
    robust_fit, RobustAdapter, RobustEstimation, RobustOptions, TrifocalAdapter,
};
use crate::estimate::serialize as ser;
use crate::estimate::trifocal::{
    trifocal_algebraic, trifocal_linear, trifocal_optimal, TrifocalFeatures, TrifocalOptions,
};
use crate::geom::{Mat34, Vec2};
use crate::tensor::Trifocal;
use serde::Serialize;

method_enum! {
    /// How [`estimate_trifocal`] estimates the tensor, with the options of that method.
    #[derive(Debug, Clone, PartialEq, Default)]
    pub enum TrifocalMethod {
        /// The normalized linear fit to 26+ equations, no internal constraint enforced (the
        /// default).
        #[default]
        Linear = "linear",
        /// A consistent tensor minimizing the algebraic error with the linear epipoles.
        Algebraic = "algebraic",
        /// The consistent gold standard over cameras and points.
        Optimal(TrifocalOptions) = "optimal",
        /// LO-MSAC over 7-triple linear samples, then the optimal refit (see
        /// [`estimate_trifocal`]; its solver's loss must stay squared, the refit choosing
        /// its own kernel).
        Robust(RobustEstimation<RobustOptions, TrifocalOptions>) = "robust",
    }
}

/// What [`estimate_trifocal`] did and found beside the tensor.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct TrifocalInfo {
    /// The report common to every estimate; its errors are the optimal 3-view reprojection
    /// errors of the triples for [`TrifocalInfo::cameras`].
    #[serde(flatten)]
    pub fit: FitInfo,
    /// Cameras in pixels reproducing the tensor (for the linear tensor, the extraction from
    /// it that reprojects the triples best).
    #[serde(serialize_with = "ser::matrices")]
    pub cameras: [Mat34; 3],
}

impl AsRef<FitInfo> for TrifocalInfo {
    fn as_ref(&self) -> &FitInfo {
        &self.fit
    }
}

/// Trifocal tensor (based in view `i`) from pixel point triples `(xi[k], xj[k], xk[k])` with
/// image noise `sigma_px` (px per coordinate), by `method` ([`TrifocalMethod`]). Unit
/// Frobenius norm; [`TrifocalInfo::cameras`] reproduce it.
///
/// The robust method runs the shared robust path ([`robust_fit`] with the
/// [`TrifocalAdapter`]): [`crate::estimate::robust::ransac_trifocal`], then, unless `refine` is
/// `None`, the optimal estimator with the total-distribution kernel over all triples from the
/// consensus' cameras and — when they add many triples — from the optimal fit to the triples
/// consistent with both robust two-view geometries `F_ij`, `F_ik`, the lower truncated exact
/// cost `Σ min(d², t²)` winning.
///
/// # Errors
/// [`crate::MvgError::InvalidInput`] for lists of different lengths, non-finite points, a bad
/// `sigma_px` or invalid options ([`crate::estimate::EstimationMethod::validate`]);
/// [`crate::MvgError::Degenerate`] when the triples do not determine a tensor or no cameras can be
/// recovered from it.
///
/// # Examples
/// ```
/// use mvg::estimate::{estimate_trifocal, TrifocalMethod};
/// use mvg::synth::protocol_j::{trial, Geometry, Motion};
///
/// let t = trial(3, Geometry::Strong, Motion::Lateral, 20, 0.0, 4)?;
/// let est = estimate_trifocal(&t.noisy[0], &t.noisy[1], &t.noisy[2], 1.0, &TrifocalMethod::Linear)?;
/// assert!(est.info.fit.rms_px < 1e-6);
/// assert_eq!(est.info.cameras.len(), 3);
/// # Ok::<(), mvg::MvgError>(())
/// ```
pub fn estimate_trifocal(
    xi: &[Vec2],
    xj: &[Vec2],
    xk: &[Vec2],
    sigma_px: f64,
    method: &TrifocalMethod,
) -> Result<Estimate<Trifocal, TrifocalInfo>> {
    check_triples(xi, xj, xk)?;
    check_finite(&[("xi", xi), ("xj", xj), ("xk", xk)])?;
    let mut fit = FitInfo::checked(method, xi.len(), sigma_px)?;
    let adapter = TrifocalAdapter { xi, xj, xk };
    let features = || TrifocalFeatures {
        points: (0..xi.len()).map(|n| [xi[n], xj[n], xk[n]]).collect(),
        ..Default::default()
    };
    let (t, cameras, res) = match method {
        TrifocalMethod::Linear | TrifocalMethod::Algebraic => {
            let t = if matches!(method, TrifocalMethod::Linear) {
                trifocal_linear(&features())?
            } else {
                trifocal_algebraic(&features())?
            };
            let model = adapter.best_cameras(&t)?;
            let var = sigma_px * sigma_px;
            let res = adapter
                .residuals_px2(&model)
                .iter()
                .map(|e| e / var)
                .collect();
            (t, model.cameras, res)
        }
        TrifocalMethod::Optimal(options) => {
            let opt = trifocal_optimal(xi, xj, xk, sigma_px, options)?;
            fit.set_summary(opt.summary);
            (opt.t, opt.cameras, opt.residuals_sq)
        }
        TrifocalMethod::Robust(options) => {
            if let Some(refine) = &options.refine {
                validate_refit_solver(&refine.solver)?;
            }
            let found = robust_fit(&adapter, sigma_px, options)?;
            if let Some(opt) = &found.fit {
                fit.set_summary(opt.summary.clone());
            }
            fit.set_robust(&found);
            return Ok(Estimate {
                model: found.model.t,
                info: TrifocalInfo {
                    fit,
                    cameras: found.model.cameras,
                },
            });
        }
    };
    fit.set_costs(&res, sigma_px);
    Ok(Estimate {
        model: t,
        info: TrifocalInfo { fit, cameras },
    })
}
