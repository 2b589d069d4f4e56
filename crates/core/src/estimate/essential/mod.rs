//! The essential matrix `E ≃ [t]× R` of calibrated cameras (`x_jᵀ E x_i = 0` in normalized
//! coordinates, `X_j = R X_i + t`, 5 degrees of freedom): 5-point, 8-point with singular-value
//! projection, decomposition with cheirality, and optimal refinement on the essential manifold.

mod decompose;
mod eight_point;
mod five_point;
pub(crate) mod refine;
mod robust;

pub use decompose::*;
pub use eight_point::*;
pub use five_point::*;
pub use refine::{essential_optimal, EssentialOptions, OptimalEssential};
pub use robust::{ransac_essential, RobustEssential};
