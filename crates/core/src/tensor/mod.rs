//! Matching tensors from cameras, their constraints, transfer, and the reconstruction equations.
//!
//! Every tensor is a single 4×4 minor of the stacked cameras (the joint-image Grassmannian,
//! [`JointImage`]), so the relative scales of F, T, Q, the epipoles and the plane homographies
//! are mutually consistent, and the depth relations hold with ratio exactly +1:
//! - `F_ji y_i = e_i^j × y_j` for `y_i = λ_i x_i = P_i X`;
//! - `Σ_a y_i^a T[a] = e_i^j y_kᵀ − y_j (e_i^k)ᵀ` (trifocal based in view `i`);
//! - `F_ji P_i = [e_i^j]× P_j` (closure) and `F_ki (P_i C_j) = e_i^k × e_j^k` (Grassmann consistency).

mod constraints;
mod equations;
mod fundamental;
mod homography;
mod joint_image;
mod quadrifocal;
mod trifocal;

pub use constraints::*;
pub use equations::{basic_system, pivot_index, reduced_rows, reduced_system};
pub use fundamental::{epipole, fundamental_from_cameras};
pub use homography::{homography_from_cameras, homography_through_plane};
pub use joint_image::{meet, minor, pair_minors, JointImage};
pub use quadrifocal::{quadrifocal_from_cameras, Quadrifocal};
pub use trifocal::{trifocal_from_cameras, Trifocal};
