//! Robust estimation: LO-MSAC with SPRT verification and PROSAC sampling, deterministic for
//! any thread count, and its two-view and three-view adapters with degeneracy tests.
//!
//! - [`lo_msac`] is the generic engine over any [`RobustProblem`] (minimal solver,
//!   least-squares solver, σ-normalized squared residual), configured by [`RobustOptions`]
//!   and reporting a [`RobustOutcome`] (model, inlier mask, MSAC cost, counters, why it
//!   stopped: a [`SearchTermination`] with its message).
//! - [`ransac_fundamental`] (7-point samples, Sampson error, χ²₁ threshold, DEGENSAC
//!   plane-and-parallax repair, GRIC model selection against a homography, reported in
//!   [`TwoViewDegeneracy`], then the parallax gate: consensus matches with a physically
//!   implausible relative depth `Z_i/Z_j`, orientation or position along the epipolar line —
//!   typically one point near an epipole, where every partner is epipolar-consistent, or,
//!   with far epipoles, a partner that fell near the line but far from the scene's relief —
//!   are removed and `F` refitted, reported in [`ParallaxGate`]; [`parallax_gate`] runs it on
//!   any `F`; configured by [`RobustFundamentalOptions`]), [`ransac_homography`] (4-point
//!   samples, homography Sampson error, χ²₂) and [`ransac_trifocal`] (7-triple linear
//!   samples, first-order error, χ²₃). Each takes the noise level `σ` of the data beside its
//!   options. They standardize each image (Hartley) once, search in standardized coordinates
//!   with residuals measured in pixels, and return models in pixels in the orientation of
//!   CONVENTIONS.md (`x_jᵀ F x_i = 0`, `x_j ≃ H x_i`, trifocal based in view `i`).
//! - [`gric`] is Torr's criterion; [`chi2_quantile`] and [`chi2_cdf`] give the thresholds.
//!
//! A search is reproducible: the same data, options and seed give a bit-identical outcome
//! whatever the number of rayon threads.

mod chi2;
mod degensac;
mod engine;
mod gric;
mod local;
pub mod parallax;
mod prosac;
pub mod relief;
mod sampling;
mod sprt;
mod trifocal;
mod two_view;

pub use chi2::{chi2_cdf, chi2_quantile, ln_gamma, regularized_gamma_p};
pub use engine::{lo_msac, RobustOptions, RobustOutcome, RobustProblem, SearchTermination};
pub use gric::gric;
pub use parallax::{parallax_gate, ParallaxGate, GATE_SIGMAS, MIN_SUPPORT};
pub use trifocal::{ransac_trifocal, RobustTrifocal};
pub use two_view::{
    ransac_fundamental, ransac_homography, RobustFundamental, RobustFundamentalOptions,
    RobustHomography, TwoViewDegeneracy, GATE_REACH, GATE_ROUNDS,
};
