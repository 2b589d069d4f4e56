//! What every estimate reports beside its model ([`FitInfo`]), and the helpers that fill it.

use super::options::EstimationMethod;
use crate::estimate::pairs::check_sigma;
use crate::estimate::robust::{RobustFit, RobustOutcome};
use crate::estimate::serialize as ser;
use crate::geom::{Mat3, Vec2};
use crate::optimize::Summary;
use nalgebra::DMatrix;
use serde::{Serialize, Serializer};

/// What every estimation reports, whatever the model; each model's info type holds one (its
/// `fit`, serialized inline) beside the model-specific parts.
///
/// `cost` and `rms_px` are taken over the inliers for robust methods and over all
/// correspondences otherwise, with `d_k` the method's error: Sampson for F, E and H from
/// linear or reduced fits, the exact geometric error for direct fits, the optimal reprojection
/// error for trifocal and quadrifocal tensors. Matrices serialize as lists of rows.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct FitInfo {
    /// The method that ran, by the name its method enum parses (`"8point"`, `"optimal"`, …).
    pub method: &'static str,
    /// Number of correspondences given.
    pub correspondences: usize,
    /// Inlier mask (robust methods).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub inliers: Option<Vec<bool>>,
    /// Number of `true` entries of `inliers` (robust methods).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub inlier_count: Option<usize>,
    /// `Σ d_k²/σ²` (χ² units).
    pub cost: f64,
    /// `√(mean d_k²)`, in pixels.
    pub rms_px: f64,
    /// Iterations of the refinement (0 for closed-form methods).
    pub iterations: usize,
    /// Report of the optimal refinement (serialized with its `converged` flag).
    #[serde(
        skip_serializing_if = "Option::is_none",
        serialize_with = "summary_with_convergence"
    )]
    pub summary: Option<Summary>,
    /// Report of the robust search (without its model and mask).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub search: Option<RobustOutcome<()>>,
    /// The noise level (px per coordinate) of the robust search's consensus: the `σ` at which
    /// the last search ran and the refit weighed, `cost` and the covariance are taken
    /// (robust methods; the caller's `σ` when the model keeps it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub consensus_sigma_px: Option<f64>,
    /// Every real root of the minimal solver (7-point F in pixels, 5-point E in calibrated
    /// coordinates); empty for the other methods.
    #[serde(
        skip_serializing_if = "Vec::is_empty",
        serialize_with = "ser::matrices"
    )]
    pub roots: Vec<Mat3>,
    /// First-order covariance of the model's parameters at the solution (optimal fits and
    /// robust refits): the row-major entries of F or H in the returned gauge, the 5 local
    /// pose parameters `(ω, τ)` of E.
    #[serde(
        skip_serializing_if = "Option::is_none",
        serialize_with = "ser::optional_matrix"
    )]
    pub covariance: Option<DMatrix<f64>>,
    /// Corrected, exactly consistent pairs `(x̂_i, x̂_j)` in pixels (direct two-view fits).
    #[serde(
        skip_serializing_if = "Option::is_none",
        serialize_with = "ser::optional_point_pairs"
    )]
    pub corrected: Option<(Vec<Vec2>, Vec<Vec2>)>,
    /// Plain-language warnings (dominant plane, poor conditioning, no convergence).
    pub warnings: Vec<String>,
}

impl FitInfo {
    /// The empty report of `method` on `correspondences` correspondences, after the checks
    /// every estimation makes first: `sigma_px` finite and > 0, the method's options valid.
    pub(super) fn checked(
        method: &impl EstimationMethod,
        correspondences: usize,
        sigma_px: f64,
    ) -> crate::error::Result<Self> {
        check_sigma(sigma_px)?;
        method.validate(correspondences)?;
        Ok(Self {
            method: method.name(),
            correspondences,
            ..Self::default()
        })
    }

    /// `cost` and `rms_px` from the squared normalized errors `res_sq` (`d_k²/σ²`), over the
    /// inliers when there is a mask.
    pub(super) fn set_costs(&mut self, res_sq: &[f64], sigma_px: f64) {
        let kept: Vec<f64> = (0..res_sq.len())
            .filter(|&k| self.inliers.as_ref().is_none_or(|m| m[k]))
            .map(|k| res_sq[k])
            .collect();
        let (s, n) = (kept.iter().sum::<f64>(), kept.len());
        self.cost = s;
        self.rms_px = if n > 0 {
            sigma_px * (s / n as f64).sqrt()
        } else {
            f64::NAN
        };
    }

    /// Record the summary of a refinement: its iterations, and a warning when it did not
    /// converge.
    pub(super) fn set_summary(&mut self, summary: Summary) {
        self.iterations = summary.iterations;
        if !summary.termination.converged() {
            self.warnings.push(format!(
                "the refinement stopped without converging ({}) after {} iterations",
                summary.termination.as_str(),
                summary.iterations
            ));
        }
        self.summary = Some(summary);
    }

    /// Record an optimal fit's report: its summary, the covariance of its `p` parameters
    /// (row-major `p × p` entries) and its corrected pairs.
    pub(super) fn set_optimal<const P: usize>(
        &mut self,
        summary: Summary,
        covariance: &nalgebra::SMatrix<f64, P, P>,
        corrected: Option<(Vec<Vec2>, Vec<Vec2>)>,
    ) {
        self.set_summary(summary);
        self.covariance = Some(DMatrix::from_fn(P, P, |r, c| covariance[(r, c)]));
        self.corrected = corrected;
    }

    /// Record what the shared robust path found: the inlier mask, the costs at the noise
    /// level it used, the search, and the iterations of all its refits (after
    /// [`FitInfo::set_optimal`] for the last refit, when there is one).
    pub(super) fn set_robust<M: Clone, F, R>(&mut self, fit: &RobustFit<M, F, R>) {
        self.inlier_count = Some(fit.inliers.iter().filter(|b| **b).count());
        self.inliers = Some(fit.inliers.clone());
        self.set_costs(&fit.residuals_sq, fit.sigma_px);
        self.consensus_sigma_px = Some(fit.sigma_px);
        self.iterations = fit.iterations;
        self.search = Some(fit.outcome.clone().map_model(|_| ()));
    }
}

/// `d²(xi[k], xj[k]) / σ²` of every pair: the squared normalized errors of a two-view model
/// for its squared pixel error `d2`.
pub(super) fn pair_errors(
    xi: &[Vec2],
    xj: &[Vec2],
    sigma_px: f64,
    d2: impl Fn(&Vec2, &Vec2) -> f64,
) -> Vec<f64> {
    let var = sigma_px * sigma_px;
    xi.iter().zip(xj).map(|(a, b)| d2(a, b) / var).collect()
}

/// A [`Summary`] serialized with its `converged` flag.
fn summary_with_convergence<S: Serializer>(
    summary: &Option<Summary>,
    s: S,
) -> Result<S::Ok, S::Error> {
    #[derive(Serialize)]
    struct WithConvergence<'a> {
        #[serde(flatten)]
        summary: &'a Summary,
        converged: bool,
    }
    summary
        .as_ref()
        .map(|summary| WithConvergence {
            summary,
            converged: summary.termination.converged(),
        })
        .serialize(s)
}
