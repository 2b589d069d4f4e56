//! Lines in projective factorization (Triggs, CVPR'96, §3–§5).
//!
//! A 3D line `L` is represented by two of its points `Y`, `Z` (via-points). Their images
//! `y_i = P_i Y`, `z_i = P_i Z` lie on the measured image lines `l_i` and, *rescaled* (with
//! their projective depths), they are columns of a rank-4 matrix exactly like rescaled image
//! points. The via-points are fixed implicitly by choosing two widely spaced points on the
//! line in a root image ([`LineBlock::root_via_points`]) and transferring them, with their
//! depths, along a tree of view pairs:
//!
//! - by fundamental matrices ([`transfer_lines`], [`transfer_via_point`]):
//!   `y_j = −(l_j × (F_ji y_i)) / (l_j · e_i^j)`, from `F_ji y_i = e_i^j × y_j`;
//! - by trifocal tensors ([`transfer_lines_trifocal`], [`TrifocalLink`]):
//!   `y_j = −(Σ_a y_i^a T[a]) l_k / (l_k · e_i^k)`, from
//!   `Σ_a y_i^a T[a] = e_i^j y_kᵀ − y_j (e_i^k)ᵀ`.
//!
//! Both are exact with tensors of true cameras; lines whose images pass near an epipole
//! (3D lines near an epipolar plane) are flagged ([`LineConditioning`]) so the caller can
//! drop or refuse them. The `3m × 2L` via-point matrix (faer) is then joined with the point
//! block (or none), balanced with each line's two columns as one group and each pair
//! orthonormalized ([`join_points_and_lines`]), factorized by
//! [`rank4_factorize`](super::rank4_factorize), and the 3D lines read back as pairs of
//! 4-vectors ([`lines_from_structure`]). For iterative refinement, the reprojected
//! via-points are moved onto the measured lines ([`corrected_via_points`]) before the next
//! factorization.
//!
//! A typical lines-only pass on standardized data:
//!
//! ```no_run
//! # use mvg::factorize::{chain_links, ChainPolicy, DepthLink, rank4_factorize, Rank4Method, BalanceOptions};
//! # use mvg::factorize::lines::*;
//! # fn run(block: &LineBlock, links: &[DepthLink]) -> mvg::Result<()> {
//! let via = block.root_via_points(0);
//! let t = transfer_lines(&block.image_lines, &via, 0, links, &LineTransferOptions::default());
//! let w = t.select(&t.kept())?;
//! let no_points = faer::Mat::<f64>::zeros(0, 0);
//! let j = join_points_and_lines(no_points.as_ref(), w.as_ref(), Some(&BalanceOptions::default()))?;
//! let f = rank4_factorize(j.w.as_ref(), Rank4Method::Svd)?;
//! let lines3d = lines_from_structure(f.x.as_ref(), 0, t.kept().len());
//! # Ok(()) }
//! ```

mod block;
mod matrix;
mod refine;
mod transfer;
mod trifocal;

pub use block::{standardized_line_block, via_points_on_line, LineBlock};
pub use matrix::{
    cameras_from_stack, join_points_and_lines, lines_from_structure, orthonormalize_line_pairs,
    project_line, set_via_point, via_point, JointMeasurement, PAIR_SINE_LIMIT,
};
pub use refine::{correct_onto_line, corrected_via_points, LineCorrection};
pub use transfer::{
    epipolar_plane_sine, transfer_lines, transfer_via_point, LineConditioning, LineTransfer,
    LineTransferOptions, EPIPOLAR_PLANE_SINE_LIMIT,
};
pub use trifocal::{
    chain_depths_trifocal, transfer_lines_trifocal, trifocal_chain_links, TrifocalLink,
};
