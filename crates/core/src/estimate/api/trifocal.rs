//! [`estimate_trifocal`]: the trifocal tensor of three views by a chosen method.

use super::fundamental::{estimate_fundamental, FundamentalMethod};
use super::info::{extent, inlier_mask, FitInfo};
use super::options::{method_enum, total_distribution, validate_refit_solver, RobustEstimation};
use super::Estimate;
use crate::error::Result;
use crate::estimate::pairs::{check_sigma, check_triples};
use crate::estimate::robust::{
    chi2_quantile, ransac_trifocal, RobustFundamentalOptions, RobustOptions,
};
use crate::estimate::serialize as ser;
use crate::estimate::trifocal::{
    cameras_from_trifocal, cameras_from_trifocal_in_frames, trifocal_algebraic, trifocal_linear,
    trifocal_optimal, triple_distance_sq, OptimalTrifocal, TrifocalFeatures, TrifocalOptions,
};
use crate::geom::{Mat34, Vec2};
use crate::optimize::SolverOptions;
use crate::standardize::{hartley, ImageTransform};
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

/// One optimal trifocal fit of the robust refinement: the subset it was fitted on, its
/// exact distances over all triples and their truncated sum.
struct TrifocalRefit {
    score: f64,
    subset: Vec<bool>,
    opt: OptimalTrifocal,
    res: Vec<f64>,
}

/// The best of the optimal trifocal fits on `candidates` (subsets of the triples) by truncated
/// exact cost, each first refitted on its own model's inliers while that cost falls: this drops
/// an outlier the set carried (one consistent with both epipolar geometries) and takes in the
/// inliers its model explains. Errors only when no candidate fits (the first error).
fn best_settled_refit(
    candidates: &[Vec<bool>],
    fit_on: impl Fn(&[bool]) -> Result<TrifocalRefit>,
    threshold_quantile: f64,
) -> Result<TrifocalRefit> {
    let settle = |mut fit: TrifocalRefit| -> TrifocalRefit {
        for _ in 0..4 {
            let own = inlier_mask(&fit.res, 3, threshold_quantile);
            if own == fit.subset {
                break;
            }
            match fit_on(&own) {
                Ok(r) if r.score < fit.score => fit = r,
                _ => break,
            }
        }
        fit
    };
    let mut best: Option<TrifocalRefit> = None;
    let mut first_error = None;
    for candidate in candidates {
        match fit_on(candidate).map(settle) {
            Ok(r) if best.as_ref().is_none_or(|b| r.score < b.score) => best = Some(r),
            Ok(_) => {}
            Err(e) => {
                first_error.get_or_insert(e);
            }
        }
    }
    best.ok_or_else(|| first_error.expect("an error when no candidate fitted"))
}

/// The triples whose pairs `(x_i, x_j)` and `(x_i, x_k)` are both inliers of the robust
/// fundamental matrices `F_ij` and `F_ik` (unrefined searches with the call's search
/// options), or `None` when either search fails.
fn pairwise_consistent_triples(
    xi: &[Vec2],
    xj: &[Vec2],
    xk: &[Vec2],
    sigma_px: f64,
    search: &RobustOptions,
) -> Option<Vec<bool>> {
    let two_view = FundamentalMethod::Robust(RobustEstimation {
        search: RobustFundamentalOptions {
            search: search.clone(),
            ..RobustFundamentalOptions::default()
        },
        refine: None,
    });
    let fij = estimate_fundamental(xi, xj, sigma_px, &two_view).ok()?;
    let fik = estimate_fundamental(xi, xk, sigma_px, &two_view).ok()?;
    let (a, b) = (fij.info.fit.inliers?, fik.info.fit.inliers?);
    Some(a.iter().zip(&b).map(|(p, q)| *p && *q).collect())
}

/// Trifocal tensor (based in view `i`) from pixel point triples `(xi[k], xj[k], xk[k])` with
/// image noise `sigma_px` (px per coordinate), by `method` ([`TrifocalMethod`]). Unit
/// Frobenius norm; [`TrifocalInfo::cameras`] reproduce it.
///
/// The robust method runs [`ransac_trifocal`]; then, unless `refine` is `None`, the optimal
/// estimator with the total-distribution kernel on the search's inliers and — when it adds
/// many triples — on the triples consistent with both robust two-view geometries `F_ij`,
/// `F_ik`, each refitted on its own inliers while the truncated exact cost `Σ min(d², t²)`
/// falls, the lower cost winning. In weak geometry (near-collinear centres of forward motion)
/// every 7-triple linear sample is poor, and the search can settle on a wrong tensor that
/// explains only part of the inliers; the two-view searches are far more reliable there.
///
/// # Errors
/// [`crate::MvgError::InvalidInput`] for lists of different lengths, non-finite points, a bad
/// `sigma_px` or invalid options ([`TrifocalMethod::validate`]); [`crate::MvgError::Degenerate`] when
/// the triples do not determine a tensor or no cameras can be recovered from it.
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
    check_sigma(sigma_px)?;
    method.validate(xi.len())?;
    let mut fit = FitInfo::new(method.name(), xi.len());
    let features = || TrifocalFeatures {
        points: (0..xi.len()).map(|n| [xi[n], xj[n], xk[n]]).collect(),
        ..Default::default()
    };
    let distances = |cams: &[Mat34; 3], idx: &mut dyn Iterator<Item = usize>| -> Vec<f64> {
        idx.map(|k| triple_distance_sq(cams, &[xi[k], xj[k], xk[k]], sigma_px))
            .collect()
    };
    // The cameras of a (possibly inconsistent) tensor that reproject the triples best: those
    // extracted in standardized coordinates, where the tensor's entries are commensurate (in
    // pixels a noisy tensor gives cameras tens of pixels off), or in pixels when the tensor is
    // consistent enough for the exact extraction to win.
    let best_cameras = |t: &Trifocal| -> Result<([Mat34; 3], Vec<f64>)> {
        let frames: [ImageTransform; 3] = [
            hartley(xi.iter().copied())?,
            hartley(xj.iter().copied())?,
            hartley(xk.iter().copied())?,
        ];
        let mut best: Option<([Mat34; 3], Vec<f64>, f64)> = None;
        let mut first_error = None;
        for c in [
            cameras_from_trifocal_in_frames(t, &frames),
            cameras_from_trifocal(t),
        ] {
            match c {
                Ok(cams) => {
                    let res = distances(&cams, &mut (0..xi.len()));
                    let total: f64 = res.iter().map(|r| r.min(1e300)).sum();
                    if best.as_ref().is_none_or(|b| total < b.2) {
                        best = Some((cams, res, total));
                    }
                }
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
        }
        match best {
            Some((cams, res, _)) => Ok((cams, res)),
            None => Err(first_error.expect("an error when no candidate")),
        }
    };
    let (t, cameras, res) = match method {
        TrifocalMethod::Linear | TrifocalMethod::Algebraic => {
            let t = if matches!(method, TrifocalMethod::Linear) {
                trifocal_linear(&features())?
            } else {
                trifocal_algebraic(&features())?
            };
            let (cams, res) = best_cameras(&t)?;
            (t, cams, res)
        }
        TrifocalMethod::Optimal(options) => {
            let opt = trifocal_optimal(xi, xj, xk, sigma_px, options)?;
            fit.set_summary(opt.summary);
            (opt.t, opt.cameras, opt.residuals_sq)
        }
        TrifocalMethod::Robust(options) => {
            let robust = ransac_trifocal(xi, xj, xk, sigma_px, &options.search)?;
            let quantile = options.search.threshold_quantile;
            let found = match &options.refine {
                Some(refine) => {
                    validate_refit_solver(&refine.solver)?;
                    let t2 = chi2_quantile(3, quantile);
                    let mask = &robust.outcome.inliers;
                    let mut candidates = vec![mask.clone()];
                    if let Some(pairwise) =
                        pairwise_consistent_triples(xi, xj, xk, sigma_px, &options.search)
                    {
                        // Only a set that adds many triples the search rejected is a different
                        // answer; a few borderline triples are settled by the refits below.
                        let found = mask.iter().filter(|v| **v).count();
                        let added = (0..xi.len()).filter(|&k| pairwise[k] && !mask[k]).count();
                        if added >= 3.max(found / 10) {
                            candidates.push(pairwise);
                        }
                    }
                    let extent_px = extent(&[xi, xj, xk]);
                    let fit_on = |subset: &[bool]| -> Result<TrifocalRefit> {
                        let idx: Vec<usize> = (0..xi.len()).filter(|&k| subset[k]).collect();
                        let pick = |x: &[Vec2]| idx.iter().map(|&k| x[k]).collect::<Vec<_>>();
                        // The total-distribution kernel caps the pull of a stray outlier in
                        // the set, which would otherwise drag the squared-error fit far off.
                        let loss = total_distribution(
                            3,
                            quantile,
                            sigma_px,
                            idx.len() as f64 / xi.len() as f64,
                            extent_px,
                        );
                        let options = TrifocalOptions {
                            solver: SolverOptions {
                                loss,
                                ..refine.solver
                            },
                        };
                        let opt =
                            trifocal_optimal(&pick(xi), &pick(xj), &pick(xk), sigma_px, &options)?;
                        let res = distances(&opt.cameras, &mut (0..xi.len()));
                        Ok(TrifocalRefit {
                            score: res.iter().map(|r| r.min(t2)).sum(),
                            subset: subset.to_vec(),
                            opt,
                            res,
                        })
                    };
                    let best = best_settled_refit(&candidates, fit_on, quantile)?;
                    fit.set_inliers(inlier_mask(&best.res, 3, quantile));
                    fit.set_summary(best.opt.summary);
                    (best.opt.t, best.opt.cameras, best.res)
                }
                None => {
                    let (cams, res) = best_cameras(&robust.t)?;
                    fit.set_inliers(robust.outcome.inliers.clone());
                    (robust.t, cams, res)
                }
            };
            fit.set_search(robust.outcome);
            found
        }
    };
    fit.set_costs(&res, sigma_px);
    Ok(Estimate {
        model: t,
        info: TrifocalInfo { fit, cameras },
    })
}
