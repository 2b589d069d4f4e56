//! Robust essential matrix: LO-MSAC over 5-point samples in calibrated coordinates, with the
//! Sampson error measured in pixels.

use super::decompose::{pose_from_essential, RelativePose};
use super::eight_point::{calibrated_points, essential_linear_raw};
use super::five_point::essential_5point_raw;
use crate::error::Result;
use crate::estimate::residuals::sampson_fundamental_sq;
use crate::estimate::robust::{lo_msac, RobustOptions, RobustOutcome, RobustProblem};
use crate::geom::{Mat3, Vec2};

/// A robustly estimated essential matrix with its relative pose.
#[derive(Debug, Clone)]
pub struct RobustEssential {
    /// `E` (`x̂_jᵀ E x̂_i = 0` in calibrated coordinates), unit Frobenius norm.
    pub e: Mat3,
    /// The pose chosen by cheirality on the inliers.
    pub pose: RelativePose,
    /// The search.
    pub outcome: RobustOutcome<Mat3>,
}

struct EssentialSearch<'a> {
    ci: Vec<Vec2>,
    cj: Vec<Vec2>,
    xi: &'a [Vec2],
    xj: &'a [Vec2],
    ki_inv: Mat3,
    kj_inv: Mat3,
    var: f64,
}

impl RobustProblem for EssentialSearch<'_> {
    type Model = Mat3;
    fn len(&self) -> usize {
        self.ci.len()
    }
    fn sample_size(&self) -> usize {
        5
    }
    fn fit_sample(&self, sample: &[usize], out: &mut Vec<Mat3>) {
        let a: Vec<Vec2> = sample.iter().map(|&k| self.ci[k]).collect();
        let b: Vec<Vec2> = sample.iter().map(|&k| self.cj[k]).collect();
        let mut sols = Vec::new();
        essential_5point_raw(&a, &b, &mut sols);
        out.extend(sols);
    }
    fn fit_inliers(&self, inliers: &[usize], weights: Option<&[f64]>) -> Option<Mat3> {
        let a: Vec<Vec2> = inliers.iter().map(|&k| self.ci[k]).collect();
        let b: Vec<Vec2> = inliers.iter().map(|&k| self.cj[k]).collect();
        essential_linear_raw(&a, &b, weights)
    }
    fn residual_sq(&self, e: &Mat3, index: usize) -> f64 {
        let f = self.kj_inv.transpose() * e * self.ki_inv;
        sampson_fundamental_sq(&f, &self.xi[index], &self.xj[index]) / self.var
    }
    fn residual_dof(&self) -> usize {
        1
    }
}

/// Robust essential matrix from pixel correspondences of cameras with intrinsics `k_i`, `k_j`
/// and noise `sigma_px` (px per coordinate):
/// LO-MSAC over 5-point samples (every real root), residual the pixel Sampson error of
/// `F = K_j⁻ᵀ E K_i⁻¹` over σ, then the pose by cheirality on the inliers.
///
/// Errors: invalid intrinsics, points or `sigma_px` → invalid input; no supported model or
/// ambiguous cheirality → degenerate.
pub fn ransac_essential(
    xi: &[Vec2],
    xj: &[Vec2],
    k_i: &Mat3,
    k_j: &Mat3,
    sigma_px: f64,
    options: &RobustOptions,
) -> Result<RobustEssential> {
    crate::estimate::pairs::check_pairs(xi, xj, 5)?;
    crate::estimate::pairs::check_sigma(sigma_px)?;
    let ci = calibrated_points(k_i, xi)?;
    let cj = calibrated_points(k_j, xj)?;
    let inv = |k: &Mat3| k.try_inverse().unwrap_or_else(Mat3::identity);
    let search = EssentialSearch {
        ci,
        cj,
        xi,
        xj,
        ki_inv: inv(k_i),
        kj_inv: inv(k_j),
        var: sigma_px * sigma_px,
    };
    let outcome = lo_msac(&search, options)?;
    let idx = outcome.inlier_indices();
    let a: Vec<Vec2> = idx.iter().map(|&k| search.ci[k]).collect();
    let b: Vec<Vec2> = idx.iter().map(|&k| search.cj[k]).collect();
    let (pose, _) = pose_from_essential(&outcome.model, &a, &b)?;
    Ok(RobustEssential {
        e: outcome.model,
        pose,
        outcome,
    })
}
