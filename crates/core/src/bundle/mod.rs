//! Bundle adjustment: the maximum-likelihood refinement of cameras and points against every
//! observation, `min Σ_ij ρ(‖x_ij − dehom(P_i X_j)‖² / σ²)`, by the sparse method of
//! [`crate::optimize::SchurMethod`] under the library's Levenberg–Marquardt search.
//!
//! - [`bundle_adjust_projective`] refines a projective reconstruction (cameras `P_i` and
//!   homogeneous points `X_j`, defined up to a world homography) with the projective gauge
//!   fixed explicitly ([`ProjectiveBundle`]).

mod projective;
#[cfg(test)]
mod tests;

pub use projective::{
    bundle_adjust_projective, BundleOptions, BundleSummary, ProjectiveBundle, ProjectiveCamera,
    ProjectivePoint, MIN_CAMERA_OBSERVATIONS,
};
