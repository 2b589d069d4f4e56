//! [`estimate_fundamental`]: the fundamental matrix `x_jᵀ F x_i = 0` by a chosen method.

use super::info::{extent, inlier_mask, FitInfo};
use super::options::{method_enum, total_distribution, RefineOptions, RobustEstimation};
use super::Estimate;
use crate::error::Result;
use crate::estimate::fundamental::{
    fundamental_7point, fundamental_8point, fundamental_optimal, OptimalFundamental, OptimalOptions,
};
use crate::estimate::pairs::check_sigma;
use crate::estimate::residuals::sampson_fundamental_sq;
use crate::estimate::robust::{
    parallax_gate, ransac_fundamental, ParallaxGate, RobustFundamental, RobustFundamentalOptions,
    TwoViewDegeneracy, GATE_ROUNDS,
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
/// The robust method runs [`ransac_fundamental`] and then, unless `refine` is `None`, refits
/// the consensus model by the optimal estimator under the total-distribution cost
/// ([`RefineOptions`]) over every correspondence the parallax gate kept, gating the refit's
/// inliers again while that rejects more; the returned inlier mask is that of the refit.
///
/// `F` is scaled to unit Frobenius norm with its largest-magnitude entry positive.
///
/// # Errors
/// [`crate::MvgError::InvalidInput`] for lists of different lengths, non-finite points, a
/// `sigma_px` that is not finite and positive, or invalid options
/// ([`FundamentalMethod::validate`]); [`crate::MvgError::Degenerate`] when the pairs do not
/// determine `F` (too few, all on a plane, no consensus).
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
    check_sigma(sigma_px)?;
    method.validate(xi.len())?;
    let mut info = FundamentalInfo {
        fit: FitInfo::new(method.name(), xi.len()),
        ..FundamentalInfo::default()
    };
    let sampson = |f: &Mat3| -> Vec<f64> {
        xi.iter()
            .zip(xj)
            .map(|(a, b)| sampson_fundamental_sq(f, a, b) / (sigma_px * sigma_px))
            .collect()
    };
    let f = match method {
        FundamentalMethod::SevenPoint => {
            let roots = fundamental_7point(xi, xj)?;
            let f = roots[0];
            info.fit.roots = roots;
            info.fit.set_costs(&sampson(&f), sigma_px);
            f
        }
        FundamentalMethod::EightPoint => {
            let f = fundamental_8point(xi, xj)?;
            info.fit.set_costs(&sampson(&f), sigma_px);
            f
        }
        FundamentalMethod::Optimal(options) => {
            let opt = fundamental_optimal(xi, xj, sigma_px, options)?;
            info.fit.set_costs(&opt.residuals_sq, sigma_px);
            info.fit
                .set_optimal(opt.summary, &opt.covariance, opt.corrected);
            opt.f
        }
        FundamentalMethod::Robust(options) => {
            let mut robust = ransac_fundamental(xi, xj, sigma_px, &options.search)?;
            if robust.degeneracy.dominant_plane {
                info.fit.warnings.push(robust.degeneracy.note.clone());
            }
            let f = match &options.refine {
                Some(refine) => {
                    let quantile = options.search.search.threshold_quantile;
                    let refit =
                        refit_fundamental_gated(xi, xj, sigma_px, &robust, refine, quantile)?;
                    info.fit.set_inliers(refit.inliers);
                    info.fit.set_costs(&refit.residuals_sq, sigma_px);
                    let opt = refit.fit;
                    info.fit
                        .set_optimal(opt.summary, &opt.covariance, opt.corrected);
                    info.fit.iterations = refit.iterations;
                    if refit.gate.count > robust.parallax.count {
                        robust.degeneracy.record_parallax_gate(&refit.gate);
                    }
                    opt.f
                }
                None => {
                    info.fit.set_inliers(robust.outcome.inliers.clone());
                    info.fit.set_costs(&sampson(&robust.f), sigma_px);
                    robust.f
                }
            };
            info.degeneracy = Some(robust.degeneracy);
            info.fit.set_search(robust.outcome);
            f
        }
    };
    Ok(Estimate { model: f, info })
}

/// The total-distribution refit of a robust F, see [`refit_fundamental_gated`].
struct GatedRefit {
    /// The last refit (over the correspondences not gated).
    fit: OptimalFundamental,
    /// `e²/σ²` of every correspondence under the refit F: the refit's error for those it
    /// used, the Sampson error for the gated ones.
    residuals_sq: Vec<f64>,
    /// Below the χ²₁ threshold and not gated.
    inliers: Vec<bool>,
    /// The gate of the search followed by those of the refits.
    gate: ParallaxGate,
    /// Refinement iterations over all refits.
    iterations: usize,
}

/// Refit a robust F by the optimal estimator under the total-distribution cost over every
/// correspondence the parallax gate kept (those it rejected carry no information on F beyond
/// an epipole they would pull), then gate the refit's inliers again and refit while that
/// rejects more, for at most [`GATE_ROUNDS`] further refits.
fn refit_fundamental_gated(
    xi: &[Vec2],
    xj: &[Vec2],
    sigma_px: f64,
    robust: &RobustFundamental,
    refine: &RefineOptions,
    quantile: f64,
) -> Result<GatedRefit> {
    let n = xi.len();
    let mut gate = robust.parallax.clone();
    let mut initial = robust.f;
    let mut iterations = 0;
    let mut round = 0;
    loop {
        let keep: Vec<usize> = (0..n).filter(|&k| !gate.is_gated(k)).collect();
        let pick = |x: &[Vec2]| keep.iter().map(|&k| x[k]).collect::<Vec<_>>();
        let (ki, kj) = (pick(xi), pick(xj));
        let kept_inliers = keep.iter().filter(|&&k| robust.outcome.inliers[k]).count();
        let loss = total_distribution(
            1,
            quantile,
            sigma_px,
            kept_inliers as f64 / keep.len().max(1) as f64,
            extent(&[xi, xj]),
        );
        let options = OptimalOptions {
            method: refine.method,
            solver: crate::optimize::SolverOptions {
                loss,
                ..refine.solver
            },
            initial: Some(initial),
        };
        let fit = fundamental_optimal(&ki, &kj, sigma_px, &options)?;
        iterations += fit.summary.iterations;
        let mut residuals_sq: Vec<f64> = (0..n)
            .map(|k| sampson_fundamental_sq(&fit.f, &xi[k], &xj[k]) / (sigma_px * sigma_px))
            .collect();
        for (r, &k) in fit.residuals_sq.iter().zip(&keep) {
            residuals_sq[k] = *r;
        }
        let mut inliers = inlier_mask(&residuals_sq, 1, quantile);
        for (k, m) in inliers.iter_mut().enumerate() {
            *m &= !gate.is_gated(k);
        }
        let again = if gate.applied && round < GATE_ROUNDS {
            parallax_gate(xi, xj, &fit.f, &inliers, sigma_px)?
        } else {
            ParallaxGate::not_applied("")
        };
        if !again.applied || again.count == 0 {
            return Ok(GatedRefit {
                fit,
                residuals_sq,
                inliers,
                gate,
                iterations,
            });
        }
        gate = gate.then(&again);
        initial = fit.f;
        round += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
