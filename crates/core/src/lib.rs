//! # mvg — multi-view geometry
//!
//! Matching tensors, projective reconstruction, autocalibration and calibrated structure from
//! motion, after W. Triggs, *Géométrie d'images multiples* (1999) and Y. Ma, J. Košecká,
//! S. Sastry, *Euclidean structure and motion from image sequences* (1998).
//!
//! One sign and index convention holds throughout:
//! cameras `λ x = P X`, centres by cofactors `C[k] = (−1)^k det(P without column k)`,
//! epipoles `e_i^j = P_j C_i`, and every matching tensor a single 4×4 minor of the stacked
//! cameras ([`tensor::JointImage`]), so that all tensor scales are mutually consistent.
#![warn(missing_docs)]

pub mod camera;
pub mod error;
pub mod estimate;
pub mod factorize;
pub mod geom;
pub mod io;
pub mod linalg;
pub mod metrics;
pub mod optimize;
pub mod pipeline;
pub mod reconstruction;
pub mod resect;
pub mod standardize;
pub mod synth;
pub mod tensor;
pub mod tracks;
pub mod triangulate;

pub use error::{Location, MvgError, Result};
pub use reconstruction::{Frame, Reconstruction, ViewCamera};
pub use tracks::Tracks;
