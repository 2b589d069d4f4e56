//! Robust estimation: LO-MSAC with SPRT verification and PROSAC sampling, deterministic for
//! any thread count, and its two-view and three-view adapters with degeneracy tests.
//!
//! - [`lo_msac`] is the generic engine over any [`RobustProblem`] (minimal solver,
//!   least-squares solver, σ-normalized squared residual), configured by [`RobustOptions`]
//!   and reporting a [`RobustOutcome`] (model, inlier mask, MSAC cost, counters, why it
//!   stopped: a [`SearchTermination`] with its message).
//! - [`ransac_fundamental`] (7-point samples, Sampson error, χ²₁ threshold, DEGENSAC
//!   plane-and-parallax repair, GRIC model selection against a homography, reported in
//!   [`TwoViewDegeneracy`], then the parallax gate: consensus matches whose orientation puts
//!   the point behind a camera ([`GateRules::Cheirality`]), or (the default rules,
//!   [`GateRules::DepthAndRelief`]) whose
//!   relative depth `Z_i/Z_j` or position along the epipolar line lies far outside the
//!   scene's, are removed and `F` refitted, reported in [`ParallaxGate`]; [`parallax_gate`]
//!   runs it on any `F`; configured by [`RobustFundamentalOptions`]), [`ransac_homography`]
//!   (4-point samples, homography Sampson error, χ²₂) and [`ransac_trifocal`] (7-triple linear
//!   samples, first-order error, χ²₃). Each takes the noise level `σ` of the data beside its
//!   options. They standardize each image (Hartley) once, search in standardized coordinates
//!   with residuals measured in pixels, and return models in pixels in the orientation of
//!   docs/conventions.md (`x_jᵀ F x_i = 0`, `x_j ≃ H x_i`, trifocal based in view `i`).
//! - [`robust_fit`] is the path every model shares: the search, then the M-estimator refit of
//!   its consensus under the total-distribution cost at the consensus' noise level, re-gated;
//!   the models enter through a [`RobustAdapter`] ([`FundamentalAdapter`],
//!   [`HomographyAdapter`], [`EssentialAdapter`], [`TrifocalAdapter`]).
//! - [`gric`] is Torr's criterion; [`chi2_quantile`] and [`chi2_cdf`] give the thresholds.
//!
//! A search is reproducible: the same data, options and seed give a bit-identical outcome
//! whatever the number of rayon threads.

pub(crate) mod adapters;
mod chi2;
mod degensac;
mod engine;
mod gric;
mod local;
pub mod parallax;
mod prosac;
mod refit;
pub mod relief;
mod sampling;
mod sprt;
mod trifocal;
mod two_view;

pub use adapters::{
    EssentialAdapter, FundamentalAdapter, HomographyAdapter, TrifocalAdapter, TrifocalCameras,
};
pub use chi2::{chi2_cdf, chi2_quantile, ln_gamma, regularized_gamma_p};
pub use engine::{lo_msac, RobustOptions, RobustOutcome, RobustProblem, SearchTermination};
pub use gric::gric;
pub use parallax::{parallax_gate, GateRules, ParallaxGate, GATE_SIGMAS, MIN_SUPPORT};
pub use refit::{
    consensus_sigma, robust_fit, total_distribution_loss, RefineOptions, Refit, RefitJob,
    RobustAdapter, RobustEstimation, RobustFit, Searched,
};
pub use trifocal::ransac_trifocal;
pub use two_view::{
    ransac_fundamental, ransac_homography, RobustFundamental, RobustFundamentalOptions,
    TwoViewDegeneracy, GATE_REACH, GATE_ROUNDS,
};
