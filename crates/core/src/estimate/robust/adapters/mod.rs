//! The models on the shared robust path ([`robust_fit`](super::robust_fit)): the
//! fundamental matrix (search [`ransac_fundamental`], refit [`fundamental_optimal`], re-gated
//! by the parallax gate) and the plane homography (search [`ransac_homography`], refit
//! [`homography_optimal`]) here, the essential matrix ([`essential`]) and the trifocal tensor
//! ([`trifocal`]) in their own modules.

mod essential;
mod trifocal;

pub use essential::EssentialAdapter;
pub use trifocal::{TrifocalAdapter, TrifocalCameras};

use super::engine::RobustOptions;
use super::parallax::parallax_gate;
use super::refit::{RefineOptions, Refit, RefitJob, RobustAdapter, Searched};
use super::two_view::{
    ransac_fundamental, ransac_homography, RobustFundamental, RobustFundamentalOptions,
};
use crate::error::Result;
use crate::estimate::fundamental::{fundamental_optimal, OptimalFundamental, OptimalOptions};
use crate::estimate::homography::{homography_optimal, OptimalHomography};
use crate::estimate::residuals::{sampson_fundamental_sq, sampson_homography_sq};
use crate::geom::{Mat3, Vec2};

impl AsRef<RobustOptions> for RobustOptions {
    fn as_ref(&self) -> &RobustOptions {
        self
    }
}

impl AsRef<RobustOptions> for RobustFundamentalOptions {
    fn as_ref(&self) -> &RobustOptions {
        &self.search
    }
}

/// The optimal two-view estimator's options of a refit `job` from `start`.
fn optimal_options(start: Mat3, job: &RefitJob<RefineOptions>) -> OptimalOptions {
    OptimalOptions {
        method: job.options.method,
        solver: job.options.solver_with(job.loss),
        initial: Some(start),
    }
}

/// The points `keep` selects.
pub(crate) fn kept(x: &[Vec2], keep: &[bool]) -> Vec<Vec2> {
    x.iter()
        .zip(keep)
        .filter(|(_, k)| **k)
        .map(|(p, _)| *p)
        .collect()
}

/// The fundamental matrix `x_jᵀ F x_i = 0` on the shared robust path, from the pixel
/// correspondences `xi[k] ↔ xj[k]`; the parallax gate's rules are those of the search's
/// options.
#[derive(Debug, Clone, Copy)]
pub struct FundamentalAdapter<'a> {
    /// Points of view `i` (px).
    pub xi: &'a [Vec2],
    /// Points of view `j` (px).
    pub xj: &'a [Vec2],
}

impl RobustAdapter for FundamentalAdapter<'_> {
    type Model = Mat3;
    type Fit = OptimalFundamental;
    type SearchReport = RobustFundamental;
    type Search = RobustFundamentalOptions;
    type Refine = RefineOptions;
    const RESIDUAL_DOF: usize = 1;
    /// `F` has 7 degrees of freedom (9 entries up to scale, `det F = 0`).
    const MODEL_DOF: usize = 7;

    fn views(&self) -> Vec<&[Vec2]> {
        vec![self.xi, self.xj]
    }

    fn search(&self, sigma_px: f64, options: &Self::Search) -> Result<Searched<Self>> {
        let found = ransac_fundamental(self.xi, self.xj, sigma_px, options)?;
        Ok((found.outcome.clone(), found))
    }

    fn residual_px2(&self, f: &Mat3, k: usize) -> f64 {
        sampson_fundamental_sq(f, &self.xi[k], &self.xj[k])
    }

    fn refit(&self, start: &Mat3, job: &RefitJob<RefineOptions>) -> Result<Refit<Self>> {
        let (a, b) = (kept(self.xi, job.keep), kept(self.xj, job.keep));
        let fit = fundamental_optimal(&a, &b, job.sigma_px, &optimal_options(*start, job))?;
        Ok(Refit::new(
            fit.f,
            fit.summary.iterations,
            fit.residuals_sq.clone(),
            fit,
        ))
    }

    /// The parallax gate of the refit's inliers, when the search's gate ran; its rejections
    /// are added to the report's gate and degeneracy.
    fn reject(
        &self,
        report: &mut RobustFundamental,
        f: &Mat3,
        inliers: &[bool],
        sigma_px: f64,
    ) -> Result<Option<Vec<bool>>> {
        if !report.parallax.applied {
            return Ok(None);
        }
        let rules = report.parallax.rules;
        let gate = parallax_gate(self.xi, self.xj, f, inliers, sigma_px, rules)?;
        if !gate.applied || gate.count == 0 {
            return Ok(None);
        }
        report.parallax = report.parallax.then(&gate);
        report.degeneracy.record_parallax_gate(&report.parallax);
        Ok(Some(gate.gated))
    }

    /// The search's own gate (which also tested matches near the threshold).
    fn search_rejections(
        &self,
        report: &mut RobustFundamental,
        _f: &Mat3,
        _inliers: &[bool],
        _sigma_px: f64,
    ) -> Result<Vec<bool>> {
        Ok((0..self.len())
            .map(|k| report.parallax.is_gated(k))
            .collect())
    }
}

/// The plane homography `x_j ≃ H x_i` on the shared robust path, from the pixel
/// correspondences `xi[k] ↔ xj[k]`.
#[derive(Debug, Clone, Copy)]
pub struct HomographyAdapter<'a> {
    /// Points of view `i` (px).
    pub xi: &'a [Vec2],
    /// Points of view `j` (px).
    pub xj: &'a [Vec2],
}

impl RobustAdapter for HomographyAdapter<'_> {
    type Model = Mat3;
    type Fit = OptimalHomography;
    type SearchReport = ();
    type Search = RobustOptions;
    type Refine = RefineOptions;
    const RESIDUAL_DOF: usize = 2;

    fn views(&self) -> Vec<&[Vec2]> {
        vec![self.xi, self.xj]
    }

    /// One search at the caller's `σ`: the second search at the consensus' noise level costs
    /// 30 % of the call and leaves the estimate as it was (protocol-J planes, n = 100, 30 %
    /// outliers, 200 seeds: mean GFR/8 1.001 with it, 1.002 without; 2.6–2.7 against
    /// 1.9 ms per call in one run on a loaded machine).
    fn searches_at_consensus_noise(&self) -> bool {
        false
    }

    fn search(&self, sigma_px: f64, options: &RobustOptions) -> Result<Searched<Self>> {
        Ok((ransac_homography(self.xi, self.xj, sigma_px, options)?, ()))
    }

    fn residual_px2(&self, h: &Mat3, k: usize) -> f64 {
        sampson_homography_sq(h, &self.xi[k], &self.xj[k])
    }

    fn refit(&self, start: &Mat3, job: &RefitJob<RefineOptions>) -> Result<Refit<Self>> {
        let (a, b) = (kept(self.xi, job.keep), kept(self.xj, job.keep));
        let fit = homography_optimal(&a, &b, job.sigma_px, &optimal_options(*start, job))?;
        Ok(Refit::new(
            fit.h,
            fit.summary.iterations,
            fit.residuals_sq.clone(),
            fit,
        ))
    }
}
