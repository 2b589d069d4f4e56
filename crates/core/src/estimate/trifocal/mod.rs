//! Estimation of the trifocal tensor (based in view `i`, 18 degrees of freedom) from point,
//! line and point–line–line correspondences, and the cameras it determines.

mod cameras;
mod linear;
mod optimal;

pub use cameras::*;
pub use linear::*;
pub use optimal::{
    optimal_point, trifocal_optimal, triple_distance_sq, OptimalTrifocal, TrifocalOptions,
};
