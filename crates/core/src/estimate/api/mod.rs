//! One entry point per tensor, each taking a typed method that carries its options — the
//! surface the command line and the Python module use: [`estimate_fundamental`]
//! ([`FundamentalMethod`]), [`estimate_homography`] ([`HomographyMethod`]),
//! [`estimate_essential`] ([`EssentialMethod`]), [`estimate_trifocal`] ([`TrifocalMethod`]),
//! [`estimate_quadrifocal`] ([`QuadrifocalMethod`]).
//!
//! Every entry point takes pixel coordinates and the image noise `σ` (px per coordinate, the
//! one noise level of the call: it scales the χ² costs, the covariances and the robust
//! thresholds), standardizes internally, and returns the model in pixels with its model's
//! info type ([`FundamentalInfo`], …): a common [`FitInfo`] (inliers, costs, iterations, the
//! refinement's and the search's reports, warnings) and the model's own findings (roots,
//! covariance, corrected pairs, degeneracy, pose, cameras). The info types derive
//! `serde::Serialize`; front ends make JSON or Python dicts from them.
//!
//! Method names (`"8point"`, `"robust"`, …) are parsed by each method enum's `FromStr`, which
//! gives the method with its default options; every options type checks itself (`validate`)
//! before the estimation runs.
//!
//! The robust methods run LO-MSAC (with SPRT and, given scores, PROSAC; see
//! [`crate::estimate::robust`]) and then, unless their `refine` is `None`, refine the
//! consensus model by the optimal estimator under the total-distribution cost over **all**
//! correspondences ([`RefineOptions`]); the returned inlier mask is that of the refined model.

mod essential;
mod fundamental;
mod homography;
mod info;
mod options;
mod quadrifocal;
mod trifocal;

pub use crate::estimate::robust::{RefineOptions, RobustEstimation};
pub use essential::{estimate_essential, EssentialInfo, EssentialMethod, OptimalEssentialOptions};
pub use fundamental::{estimate_fundamental, FundamentalInfo, FundamentalMethod};
pub use homography::{estimate_homography, HomographyInfo, HomographyMethod};
pub use info::FitInfo;
pub use options::{EstimationMethod, Validate};
pub use quadrifocal::{estimate_quadrifocal, QuadrifocalInfo, QuadrifocalMethod};
pub use trifocal::{estimate_trifocal, TrifocalInfo, TrifocalMethod};

/// A model with what its estimation did and found (`I`: the model's info type).
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate<M, I> {
    /// The estimated model, in pixels.
    pub model: M,
    /// What was done and found.
    pub info: I,
}
