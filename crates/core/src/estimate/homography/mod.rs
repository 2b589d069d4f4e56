//! Plane homographies `x_j ≃ H x_i` (8 degrees of freedom): normalized DLT, minimal 4-point,
//! statistically optimal, robust.

mod dlt;
pub(crate) mod optimal;

pub use dlt::*;
pub use optimal::{homography_optimal, OptimalHomography};
