//! The trifocal tensor on the shared robust path
//! ([`robust_fit`](crate::estimate::robust::robust_fit)): search [`ransac_trifocal`], refit
//! [`trifocal_optimal`] over cameras and points, residual the optimal 3-view reprojection
//! error.
//!
//! **The starts.** The refit over all triples starts from the optimal tensor of the search's
//! consensus: the linear tensor of the search is not consistent, and the cameras extracted
//! from it can lie far from that optimum, where a refit over all triples stalls. In weak
//! geometry (near-collinear centres of forward motion) every 7-triple linear sample is poor,
//! and the search can settle on a wrong tensor that explains only part of the inliers, while
//! the two-view searches are far more reliable there. The triples consistent with both robust
//! fundamental matrices `F_ij` and `F_ik` then give a second start — the optimal tensor
//! fitted to them — when they add many triples to the search's consensus; both starts are
//! refitted over all triples and the lower truncated cost wins.

use super::kept;
use crate::error::Result;
use crate::estimate::robust::{
    ransac_fundamental, ransac_trifocal, total_distribution_loss, Refit, RefitJob, RobustAdapter,
    RobustFundamentalOptions, RobustOptions, RobustOutcome, Searched,
};
use crate::estimate::trifocal::{
    cameras_from_trifocal, cameras_from_trifocal_in_frames, trifocal_optimal, triple_distance_sq,
    OptimalTrifocal, TrifocalOptions,
};
use crate::geom::{Mat34, Vec2};
use crate::standardize::hartley;
use crate::tensor::Trifocal;

/// A trifocal tensor in pixels with cameras reproducing it (for an inconsistent tensor, the
/// cameras extracted from it that reproject the triples best).
#[derive(Debug, Clone, PartialEq)]
pub struct TrifocalCameras {
    /// The tensor, based in view `i`.
    pub t: Trifocal,
    /// `P_i`, `P_j`, `P_k` in pixels.
    pub cameras: [Mat34; 3],
}

impl TrifocalCameras {
    /// The tensor and cameras of an optimal fit.
    pub fn of(fit: &OptimalTrifocal) -> Self {
        Self {
            t: fit.t,
            cameras: fit.cameras,
        }
    }
}

/// The point triples `(xi[k], xj[k], xk[k])` (px) on the shared robust path.
#[derive(Debug, Clone, Copy)]
pub struct TrifocalAdapter<'a> {
    /// Points of view `i`.
    pub xi: &'a [Vec2],
    /// Points of view `j`.
    pub xj: &'a [Vec2],
    /// Points of view `k`.
    pub xk: &'a [Vec2],
}

impl TrifocalAdapter<'_> {
    /// Triple `k`.
    fn triple(&self, k: usize) -> [Vec2; 3] {
        [self.xi[k], self.xj[k], self.xk[k]]
    }

    /// The cameras of a (possibly inconsistent) tensor that reproject the triples best, with
    /// the tensor: those extracted in standardized coordinates, where the tensor's entries are
    /// commensurate (in pixels a noisy tensor gives cameras tens of pixels off), or in pixels
    /// when the tensor is consistent enough for the exact extraction to win.
    ///
    /// Errors: those of the extraction when neither succeeds (the first).
    pub fn best_cameras(&self, t: &Trifocal) -> Result<TrifocalCameras> {
        let frames = [
            hartley(self.xi.iter().copied())?,
            hartley(self.xj.iter().copied())?,
            hartley(self.xk.iter().copied())?,
        ];
        let mut best: Option<([Mat34; 3], f64)> = None;
        let mut first_error = None;
        for extracted in [
            cameras_from_trifocal_in_frames(t, &frames),
            cameras_from_trifocal(t),
        ] {
            match extracted {
                Ok(cameras) => {
                    let total: f64 = (0..self.xi.len())
                        .map(|k| triple_distance_sq(&cameras, &self.triple(k), 1.0).min(1e300))
                        .sum();
                    if best.as_ref().is_none_or(|b| total < b.1) {
                        best = Some((cameras, total));
                    }
                }
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
        }
        match best {
            Some((cameras, _)) => Ok(TrifocalCameras { t: *t, cameras }),
            None => Err(first_error.expect("an error when no extraction succeeded")),
        }
    }

    /// The triples whose pairs `(x_i, x_j)` and `(x_i, x_k)` are both inliers of the robust
    /// fundamental matrices `F_ij` and `F_ik` (searches with the search options), or `None`
    /// when either search fails.
    fn pairwise_consistent(&self, sigma_px: f64, search: &RobustOptions) -> Option<Vec<bool>> {
        let options = RobustFundamentalOptions {
            search: search.clone(),
            ..RobustFundamentalOptions::default()
        };
        let fij = ransac_fundamental(self.xi, self.xj, sigma_px, &options).ok()?;
        let fik = ransac_fundamental(self.xi, self.xk, sigma_px, &options).ok()?;
        let (a, b) = (fij.outcome.inliers, fik.outcome.inliers);
        Some(a.iter().zip(&b).map(|(p, q)| *p && *q).collect())
    }

    /// The optimal tensor of the triples `subset` marks, from their linear tensor, under the
    /// total-distribution kernel (which caps the pull of a stray outlier among them that would
    /// drag a squared-error fit far off); `None` when it fails.
    fn fit_subset(
        &self,
        subset: &[bool],
        sigma_px: f64,
        search: &RobustOptions,
        refine: &TrifocalOptions,
    ) -> Option<TrifocalCameras> {
        let share = subset.iter().filter(|p| **p).count() as f64 / self.len() as f64;
        let loss = total_distribution_loss(
            3,
            share,
            sigma_px,
            self.extent_px(),
            search.threshold_quantile,
        );
        let options = TrifocalOptions {
            solver: crate::optimize::SolverOptions {
                loss,
                ..refine.solver
            },
            initial: None,
        };
        let [a, b, c] = [self.xi, self.xj, self.xk].map(|x| kept(x, subset));
        let fit = trifocal_optimal(&a, &b, &c, sigma_px, &options).ok()?;
        Some(TrifocalCameras::of(&fit))
    }
}

impl RobustAdapter for TrifocalAdapter<'_> {
    type Model = TrifocalCameras;
    type Fit = OptimalTrifocal;
    type SearchReport = ();
    type Search = RobustOptions;
    type Refine = TrifocalOptions;

    const RESIDUAL_DOF: usize = 3;

    fn views(&self) -> Vec<&[Vec2]> {
        vec![self.xi, self.xj, self.xk]
    }

    /// One search at the caller's `σ`: the linear tensor's cameras overstate the consensus'
    /// noise, and a second search at that level accepts more outliers (protocol J, strong
    /// geometry, n = 100, 100 trials: robust GFR/18 1.133 at 30 % and 1.113 at 50 % outliers
    /// with it, 1.025 and 1.056 without; the optimum on the true inliers 0.968 and 0.985).
    fn searches_at_consensus_noise(&self) -> bool {
        false
    }

    fn search(&self, sigma_px: f64, options: &RobustOptions) -> Result<Searched<Self>> {
        let found = ransac_trifocal(self.xi, self.xj, self.xk, sigma_px, options)?;
        let model = self.best_cameras(&found.model)?;
        Ok((found.map_model(|_| model), ()))
    }

    /// The optimal 3-view reprojection error through the model's cameras.
    fn residual_px2(&self, model: &TrifocalCameras, k: usize) -> f64 {
        triple_distance_sq(&model.cameras, &self.triple(k), 1.0)
    }

    /// Over the kept triples that are inliers of `start`, not all the kept ones: under the
    /// total-distribution cost the outliers still pull a tensor refitted over every triple
    /// (protocol J, strong geometry, n = 100, 100 trials, both searching at the consensus'
    /// noise level: robust GFR/18 1.157 at 30 % outliers and 1.262 at 50 % over all triples,
    /// 1.133 and 1.113 over the start's inliers). The residuals of the kept triples left out
    /// are those of the refit's cameras.
    fn refit(
        &self,
        start: &TrifocalCameras,
        job: &RefitJob<TrifocalOptions>,
    ) -> Result<Refit<Self>> {
        let var = job.sigma_px * job.sigma_px;
        let subset: Vec<bool> = (0..self.len())
            .map(|k| job.keep[k] && self.residual_px2(start, k) < job.threshold_sq * var)
            .collect();
        let options = TrifocalOptions {
            solver: crate::optimize::SolverOptions {
                loss: job.loss,
                ..job.options.solver
            },
            initial: Some(start.cameras),
        };
        let [a, b, c] = [self.xi, self.xj, self.xk].map(|x| kept(x, &subset));
        let fit = trifocal_optimal(&a, &b, &c, job.sigma_px, &options)?;
        let model = TrifocalCameras::of(&fit);
        let mut fitted = fit.residuals_sq.iter();
        let residuals_sq = (0..self.len())
            .filter(|&k| job.keep[k])
            .map(|k| match subset[k] {
                true => fitted.next().copied().unwrap_or(f64::INFINITY),
                false => self.residual_px2(&model, k) / var,
            })
            .collect();
        Ok(Refit::new(model, fit.summary.iterations, residuals_sq, fit))
    }

    /// The optimal tensors of the search's consensus (or, when that fit fails, the search's
    /// model) and of the pairwise-consistent triples when they add at least a tenth (and 3)
    /// to the consensus (see the module documentation); a few borderline triples are settled
    /// by the refit itself. The linear tensor of the search is not consistent, and its
    /// cameras can lie far from the consensus' optimum, where the refit over all triples
    /// would stall.
    fn refit_starts(
        &self,
        outcome: &RobustOutcome<TrifocalCameras>,
        _report: &(),
        sigma_px: f64,
        search: &RobustOptions,
        refine: &TrifocalOptions,
    ) -> Vec<TrifocalCameras> {
        let consensus = &outcome.inliers;
        let mut starts = vec![self
            .fit_subset(consensus, sigma_px, search, refine)
            .unwrap_or_else(|| outcome.model.clone())];
        if let Some(pairwise) = self.pairwise_consistent(sigma_px, search) {
            let added = (0..self.len())
                .filter(|&k| pairwise[k] && !consensus[k])
                .count();
            if added >= 3.max(outcome.inlier_count / 10) {
                starts.extend(self.fit_subset(&pairwise, sigma_px, search, refine));
            }
        }
        starts
    }
}
