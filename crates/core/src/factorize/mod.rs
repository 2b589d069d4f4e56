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
//! - [`balance`]: rescaling of `W` (columns and row triplets) or of the depth matrix (rows and
//!   columns) so that no image or point dominates the factorization.
//! - [`rank4`]: the rank-4 factorization itself, by exact thin SVD or by an output-sensitive
//!   `O(m n r)` subspace iteration, with the diagnostics `σ1/σ4` (conditioning of the
//!   reconstruction) and `σ4/σ5` (closeness of `W` to rank 4) used to judge the depths.
//!
//! Stages to come, built on it: the recovery of the projective depths `λ_ip` from
//! fundamental matrices and epipoles chained through the views (depths); the rebalancing of
//! `W` by alternating row-triplet and column rescalings so that the factorization is not
//! dominated by a few images or points (balancing); the iteration that re-reads depths from
//! the factorization, `λ_ip ∝ (P_i X_p)₃`, and refactorizes (iteration); lines, entered as
//! pairs of via-points transferred into every image (lines); and measurement matrices with
//! missing entries (missing data).

pub mod balance;
pub mod depths;
pub mod lines;
pub mod rank4;

pub use balance::{balance_depths, balance_measurement, BalanceOptions, BalanceReport, Balancing};
pub use depths::{chain_depths, chain_links, ChainPolicy, DepthChain, DepthLink};
pub use lines::{
    join_points_and_lines, transfer_lines, transfer_lines_trifocal, LineTransfer, TrifocalLink,
};
pub use rank4::{rank4_factorize, Rank4, Rank4Method};
