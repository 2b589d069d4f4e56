//! The essential matrix on the shared robust path: search [`ransac_essential`], refit
//! [`essential_optimal`], rejecting the matches that triangulate behind a camera.

use super::kept;
use crate::error::Result;
use crate::estimate::essential::{
    essential_optimal, ransac_essential, EssentialOptions, OptimalEssential, RelativePose,
    RobustEssential,
};
use crate::estimate::residuals::sampson_fundamental_sq;
use crate::estimate::robust::{
    parallax_gate, GateRules, RefineOptions, Refit, RefitJob, RobustAdapter, RobustOptions,
    Searched,
};
use crate::geom::{Mat3, Vec2};

/// The essential matrix of cameras with intrinsics `k_i`, `k_j` on the shared robust path
/// ([`robust_fit`](crate::estimate::robust::robust_fit)): search [`ransac_essential`], refit
/// [`essential_optimal`] on the manifold of relative poses, residual the pixel Sampson error of
/// `F = K_j⁻ᵀ E K_i⁻¹`, rejecting after each refit the matches that triangulate behind a camera.
#[derive(Debug, Clone, Copy)]
pub struct EssentialAdapter<'a> {
    /// Points of view `i` (px).
    pub xi: &'a [Vec2],
    /// Points of view `j` (px).
    pub xj: &'a [Vec2],
    /// Intrinsics of camera `i`.
    pub k_i: &'a Mat3,
    /// Intrinsics of camera `j`.
    pub k_j: &'a Mat3,
}

impl EssentialAdapter<'_> {
    /// The pixel fundamental matrix `K_j⁻ᵀ E K_i⁻¹` of a pose (the intrinsics are invertible:
    /// the search refuses singular ones).
    fn pixel_fundamental(&self, pose: &RelativePose) -> Mat3 {
        let inv = |k: &Mat3| k.try_inverse().unwrap_or_else(Mat3::identity);
        inv(self.k_j).transpose() * pose.essential() * inv(self.k_i)
    }
}

impl RobustAdapter for EssentialAdapter<'_> {
    type Model = RelativePose;
    type Fit = OptimalEssential;
    type SearchReport = RobustEssential;
    type Search = RobustOptions;
    type Refine = RefineOptions;
    const RESIDUAL_DOF: usize = 1;

    fn views(&self) -> Vec<&[Vec2]> {
        vec![self.xi, self.xj]
    }

    fn search(&self, sigma_px: f64, options: &RobustOptions) -> Result<Searched<Self>> {
        let found = ransac_essential(self.xi, self.xj, self.k_i, self.k_j, sigma_px, options)?;
        let pose = found.pose;
        Ok((found.outcome.clone().map_model(|_| pose), found))
    }

    fn residual_px2(&self, pose: &RelativePose, k: usize) -> f64 {
        sampson_fundamental_sq(&self.pixel_fundamental(pose), &self.xi[k], &self.xj[k])
    }

    /// The pixel fundamental matrix once for all data.
    fn residuals_px2(&self, pose: &RelativePose) -> Vec<f64> {
        let f = self.pixel_fundamental(pose);
        self.xi
            .iter()
            .zip(self.xj)
            .map(|(a, b)| sampson_fundamental_sq(&f, a, b))
            .collect()
    }

    fn refit(&self, start: &RelativePose, job: &RefitJob<RefineOptions>) -> Result<Refit<Self>> {
        let options = EssentialOptions {
            method: job.options.method,
            solver: job.options.solver_with(job.loss),
        };
        let (a, b) = (kept(self.xi, job.keep), kept(self.xj, job.keep));
        let fit = essential_optimal(&a, &b, self.k_i, self.k_j, start, job.sigma_px, &options)?;
        Ok(Refit::new(
            fit.pose,
            fit.summary.iterations,
            fit.residuals_sq.clone(),
            fit,
        ))
    }

    /// The orientation test of the parallax gate ([`GateRules::Cheirality`]) on the pixel
    /// fundamental matrix of the pose: a consensus match whose oriented epipolar constraint
    /// differs beyond the noise from the sign the inliers share triangulates behind a camera.
    /// In forward motion such matches gather near the epipoles, where any partner is
    /// epipolar-consistent, and pull the epipole.
    fn reject(
        &self,
        _report: &mut RobustEssential,
        pose: &RelativePose,
        inliers: &[bool],
        sigma_px: f64,
    ) -> Result<Option<Vec<bool>>> {
        let f = self.pixel_fundamental(pose);
        let rules = GateRules::Cheirality;
        let gate = parallax_gate(self.xi, self.xj, &f, inliers, sigma_px, rules)?;
        Ok((gate.applied && gate.count > 0).then_some(gate.gated))
    }
}
