//! Estimation of matching tensors from image correspondences: minimal, linear, statistically
//! optimal and robust estimators of the fundamental matrix, plane homographies, the essential
//! matrix, and the trifocal and quadrifocal tensors.
//!
//! The structure follows the library architecture of Triggs, *Optimal estimation of matching
//! constraints* (Triggs, SMILE'98, §4): four separable parts, so that a new model or error model is
//! one new type rather than a new optimizer.
//! 1. the **model and its parametrization** — internal constraints (`det F = 0`), gauge
//!    freedoms (scale, choice of plane) and the retraction after a step;
//! 2. the **feature groups and error model** — normalized residuals, robust kernels with Triggs'
//!    second-order correction;
//! 3. the **numerical method** — reduced (Sampson / gradient-weighted) or direct with
//!    per-feature elimination, constrained steps by local elimination;
//! 4. the **search control** — Levenberg–Marquardt damping and convergence tests, reporting a
//!    [`crate::optimize::Summary`].
//!
//! [`crate::optimize`] holds parts 2–4 (shared with every other optimizer of the library);
//! each model module here holds its parametrization and estimators.
//! All estimators standardize the image coordinates first (Hartley), work in double precision,
//! and return models in the input's pixel frame, in the orientation of docs/conventions.md:
//! `x_jᵀ F x_i = 0`, `x_j ≃ H x_i`, `x_jᵀ E x_i = 0`, trifocal based in view `i`.

mod api;
pub mod essential;
pub mod fundamental;
pub mod homography;
pub(crate) mod pairs;
pub mod quadrifocal;
pub mod residuals;
pub mod robust;
mod serialize;
pub mod trifocal;

pub use api::{
    estimate_essential, estimate_fundamental, estimate_homography, estimate_quadrifocal,
    estimate_trifocal, EssentialInfo, EssentialMethod, Estimate, EstimationMethod, FitInfo,
    FundamentalInfo, FundamentalMethod, HomographyInfo, HomographyMethod, OptimalEssentialOptions,
    QuadrifocalInfo, QuadrifocalMethod, RefineOptions, RobustEstimation, TrifocalInfo,
    TrifocalMethod, Validate,
};

/// The orthonormal pair `[u₁, u₂]` completing the unit vector `v` to a right-handed basis
/// (`u₁ = v × a / ‖v × a‖` for the coordinate axis `a` least aligned with `v`, `u₂ = v × u₁`):
/// the tangent plane of the sphere at `v` (epipoles, translation directions), or the lines
/// through the image point `v`.
pub(crate) fn orthonormal_complement(v: &crate::geom::Vec3) -> [crate::geom::Vec3; 2] {
    let axis = crate::geom::Vec3::ith(v.abs().imin(), 1.0);
    let u1 = v.cross(&axis).normalize();
    [u1, v.cross(&u1)]
}
