//! The fundamental matrix `F` (`x_jᵀ F x_i = 0`, `l_j = F x_i`, `det F = 0`, 7 degrees of
//! freedom): 7-point, normalized 8-point, statistically optimal, robust.

mod differential;
pub(crate) mod eight_point;
pub(crate) mod manifold;
pub(crate) mod optimal;
mod plane_parallax;
mod seven_point;

pub use differential::{fundamental_update, FundamentalUpdate};
pub use eight_point::*;
pub use optimal::{fundamental_optimal, OptimalFundamental, OptimalMethod, OptimalOptions};
pub use plane_parallax::fundamental_plane_parallax;
pub use seven_point::*;
