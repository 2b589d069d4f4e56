//! Linear estimation of the quadrifocal tensor from point correspondences in four views, and
//! the cameras it determines.

mod cameras;
mod linear;

pub use cameras::*;
pub use linear::*;
