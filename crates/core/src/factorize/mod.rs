//! Projective factorization (Sturm–Triggs).
//!
//! With a self-consistent set of projective depths `λ_ip`, the *rescaled measurement matrix*
//!
//! ```text
//!       ⎡ λ_11 x_11  …  λ_1n x_1n ⎤   ⎡ P_1 ⎤
//!   W = ⎢     ⋮              ⋮    ⎥ = ⎢  ⋮  ⎥ ( X_1 … X_n )
//!       ⎣ λ_m1 x_m1  …  λ_mn x_mn ⎦   ⎣ P_m ⎦
//! ```
//!
//! (`3m × n`: `m` views, `n` points) has rank at most 4, so factorizing it as `W ≈ P X` with
//! `P` (`3m × 4`) and `X` (`4 × n`) recovers projective motion and structure at once, up to
//! `P → P T⁻¹`, `X → T X` for any nonsingular 4×4 `T`. With noise `W` is only approximately of
//! rank 4 and the best rank-4 approximation in the Frobenius norm (Eckart–Young) is taken.
//!
//! This module holds the stages of that method. Present now:
//!
//! - [`depths`]: projective depths chained through a tree of view pairs from
//!   `F_ji y_i = e_i^j × y_j`.
//! - [`pairs`]: the pairwise fundamental matrices and epipoles of the chain, estimated in
//!   pixels by a pluggable estimator and moved to the standardized frames.
//! - [`tree`]: a quality measure of each pair's depth transfer and the maximum-quality
//!   spanning tree of the views, rooted at its centre.
//! - [`joint`]: redundant depth equations made scale-consistent and solved jointly per point,
//!   and [`recover_depths`], from pixels to depths in one call.
//! - [`balance`]: rescaling of `W` (columns and row triplets) or of the depth matrix (rows and
//!   columns) so that no image or point dominates the factorization.
//! - [`rank4`]: the rank-4 factorization itself (faer), by exact thin SVD or by an
//!   output-sensitive `O(m n r)` subspace iteration, with the diagnostics `σ1/σ4` (conditioning of the
//!   reconstruction) and `σ4/σ5` (closeness of `W` to rank 4) used to judge the depths.
//! - [`iterate`]: the iteration that re-reads the depths from the factorization, with a guard
//!   against the collapsing false solutions; [`affine`]: the Tomasi–Kanade baseline.
//! - [`lines`]: lines as pairs of via-points transferred into every image by fundamental
//!   matrices or trifocal tensors, balanced and factorized with the points.
//! - [`projective`]: the whole method from pixels to cameras and points ([`factorize`]);
//!   [`with_lines`]: points and lines together ([`factorize_with_lines`]).
//!
//! Still to come: measurement matrices with missing entries (missing data).

pub mod affine;
pub mod balance;
pub mod depths;
pub mod iterate;
pub mod joint;
pub mod lines;
mod observations;
pub mod pairs;
pub mod projective;
pub mod rank4;
pub mod tree;
pub mod with_lines;

pub use affine::{affine_factorize, AffineFactorization};
pub use balance::{
    balance_depths, balance_measurement, balance_scales, BalanceOptions, BalanceReport,
    BalanceScales, Balancing,
};
pub use depths::{chain_depths, chain_links, ChainPolicy, DepthChain, DepthLink};
pub use iterate::{
    affine_depths, iterate_factorization, measurement_matrix, reprojection_error, CostFrame,
    DegeneracyGuard, IterateOptions, Iterated, IterationCost, ReprojectionError, StopReason,
};
pub use joint::{
    joint_depths, recover_depths, DepthOptions, DepthRecovery, JointEquations, LinkScales,
};
pub use lines::{
    join_points_and_lines, transfer_lines, transfer_lines_trifocal, LineTransfer, TrifocalLink,
};
pub use pairs::{
    estimate_links, EstimatedLink, PairEstimation, PairEstimator, PairFit, PairFundamental,
};
pub use projective::{
    factorize, factorize_tracks, DepthStart, Factorization, FactorizeInfo, FactorizeNames,
    FactorizeOptions,
};
pub use rank4::{rank4_factorize, Rank4, Rank4Method};
pub use tree::{max_spanning_tree, plan_links, LinkPlan, PairQuality, SpanningTree, TreeOptions};
pub use with_lines::{factorize_with_lines, LineFactorization};
