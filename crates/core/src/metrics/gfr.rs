//! The ground-truth feature residual (GFR) of protocol J (docs/protocols.md; Triggs, *Optimal
//! estimation of matching constraints*, SMILE'98, §5): the residual of the noise-free
//! features from an estimated relation.
//!
//! GFR is the squared Mahalanobis distance of the *noise-free* features from the *estimated*
//! matching relation, summed over the features used. For a statistically optimal estimator it
//! follows `χ²_ν` whatever the number of features (`ν` = 7 for F, 8 for H, 5 for E, 18 for the
//! trifocal tensor); a biased estimator's GFR grows with `n`. The scenes are
//! [`crate::synth::protocol_j`]'s.

use crate::estimate::residuals::{sampson_fundamental_sq, sampson_homography_sq};
use crate::geom::{Mat3, Vec2};

/// GFR of an estimated F (`x_jᵀ F x_i = 0`): `Σ d²(x̄_i, x̄_j; F) / σ²` with the first-order
/// (Sampson) distance of each noise-free pair — exact to first order, as the noise-free pairs
/// lie within the estimation error of the estimated variety.
pub fn gfr_fundamental(f: &Mat3, clean_i: &[Vec2], clean_j: &[Vec2], sigma: f64) -> f64 {
    clean_i
        .iter()
        .zip(clean_j)
        .map(|(a, b)| sampson_fundamental_sq(f, a, b))
        .sum::<f64>()
        / (sigma * sigma)
}

/// GFR of an estimated homography (`x_j ≃ H x_i`): first-order Mahalanobis distances of the
/// noise-free pairs, over σ².
pub fn gfr_homography(h: &Mat3, clean_i: &[Vec2], clean_j: &[Vec2], sigma: f64) -> f64 {
    clean_i
        .iter()
        .zip(clean_j)
        .map(|(a, b)| sampson_homography_sq(h, a, b))
        .sum::<f64>()
        / (sigma * sigma)
}
