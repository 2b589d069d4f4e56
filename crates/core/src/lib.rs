//! # mvg — multi-view geometry
//!
//! Matching tensors, projective reconstruction, autocalibration and calibrated structure from
//! motion, after W. Triggs, *Géométrie d'images multiples* (1999) and Y. Ma, J. Košecká,
//! S. Sastry, *Euclidean structure and motion from image sequences* (1998).
//!
//! One sign and index convention holds throughout:
//! cameras `λ x = P X`, centres by cofactors `C[k] = (−1)^k det(P without column k)`,
//! epipoles `e_i^j = P_j C_i`, and every matching tensor a single 4×4 minor of the stacked
//! cameras ([`tensor::JointImage`]), so that all tensor scales are mutually consistent. The
//! repository's `docs/conventions.md` states the convention, the identities it makes exact and
//! the errata of the printed papers; `docs/protocols.md` the experiments reproduced from them;
//! `docs/references.md` the papers and the short names under which the code cites them.
//!
//! # A tour
//!
//! Each stage is a module with one job, usable on its own; the defining relation of each:
//!
//! - **Tracks** ([`Tracks`], read by [`io`]): `m` views × `n` tracks of pixel observations
//!   `x_ij = (u, v)`, `u` right and `v` down, with visibility. The readers are where input is
//!   checked (finite numbers, ids, shapes), with errors naming the file, line and reason.
//! - **Cameras** ([`camera`]): `λ x = P X`; the centre `P C = 0` by cofactors; a finite camera
//!   splits as `P = s K [R | t]` with `det R = +1`, `diag K > 0`, `K[2][2] = 1`
//!   ([`camera::decompose`]).
//! - **Standardization** ([`standardize`]): `x' = T x` per image (Hartley: centroid 0, mean
//!   distance √2; or the unit box), and back by `P = T⁻¹ P'`. Every estimation standardizes.
//! - **Matching tensors from cameras** ([`tensor`]), with `P^a` the row `a` of `P`:
//!   `F_ji[b][a] = (−1)^(a+b) det[P_i without row a ; P_j without row b]`, so that
//!   `x_jᵀ F_ji x_i = 0`; the trifocal tensor based in view `i`, `T[a][b][c] =
//!   (−1)^a det[P_i without row a ; P_j^b ; P_k^c]`; the quadrifocal tensor `Q[a][b][c][d] =
//!   det[P_1^a ; P_2^b ; P_3^c ; P_4^d]`; plane homographies. With them the depth relations
//!   `F_ji y_i = e_i^j × y_j` and `Σ_a y_i^a T[a] = e_i^j y_kᵀ − y_j (e_i^k)ᵀ` hold exactly for
//!   `y_i = λ_i x_i = P_i X`.
//! - **Triangulation** ([`triangulate`]): `X` is the least-squares null vector of the reduced
//!   rows `x_i^k P_i^a − x_i^a P_i^k` of all views, reweighted by the depths towards the
//!   geometric optimum.
//! - **Resection** ([`resect`]): `P` from `n ≥ 6` known points as the null vector of the DLT
//!   rows `x^k (P^a · X) − x^a (P^k · X) = 0`, linear in the 12 entries of `P`.
//! - **Estimation** ([`estimate`]): tensors from correspondences — minimal, linear, optimal
//!   (`min Σ_i ρ(‖e_i‖²)` over the model `u` and the corrected features `x_i` subject to
//!   `c(x_i, u) = 0` and the model's own constraints, such as `det F = 0`) and robust.
//! - **Optimization** ([`optimize`]): the framework every optimizer goes through. A
//!   [`optimize::Problem`] (parametrization, constraints, gauge, retraction, normalized
//!   residuals `e_i`) is solved for `min Σ ρ(‖e_i‖²)` by constrained Levenberg–Marquardt,
//!   which reports an [`optimize::Summary`].
//! - **Projective factorization** ([`factorize`]): with consistent depths the rescaled
//!   measurement matrix `W = [λ_ij x_ij]` (`3m × n`) equals `P X` and has rank 4; depths come
//!   from `F_ji y_i = e_i^j × y_j` along a tree of view pairs, and `W` is balanced and factorized
//!   at rank 4, optionally iterated; lines enter as pairs of via-points.
//! - **Bundle adjustment** ([`bundle`]): `min Σ_ij ρ(‖x_ij − dehom(P_i X_j)‖² / σ²)` over the
//!   `11m + 3n − 15` essential parameters of a projective reconstruction, by the sparse
//!   method of [`optimize::SchurMethod`] (points eliminated, reduced camera system by
//!   Cholesky).
//! - **Metrics** ([`metrics`]): `normalized_cost = sqrt(E / 2V)` and `rms_point = sqrt(E / V)`
//!   for `E` the sum of squared residuals over `V` observations; the floors `σ sqrt(1 − d/N)` of
//!   maximum-likelihood fits; 3D errors after similarity or projective alignment.
//! - **Synthetic scenes** ([`synth`]): one seeded generator per experiment protocol.
//! - **Reconstructions** ([`Reconstruction`], written by [`io::reconstruction`]): cameras per
//!   view and points per track in a projective or metric [`Frame`].
//! - **Pipeline** ([`pipeline`]): stages wired together (the demonstration of the command line).
//!
//! Failures are one [`MvgError`]: invalid input (where and why), degenerate data (what and what
//! would fix it), or an iteration that did not converge.
//!
//! # Example
//!
//! A seeded scene of the circular motion of Sturm & Triggs (ECCV'96, §4.1), its tensors, and
//! its points triangulated from the true cameras, scored against the statistical floor:
//!
//! ```
//! use mvg::metrics::{ml_residual_floor, projective_measurements, reprojection_stats_of};
//! use mvg::synth::{generate, Noise, Protocol, SynthOptions};
//! use mvg::tensor::JointImage;
//! use mvg::triangulate::{triangulate_tracks, TriangulateOptions};
//!
//! let (views, points, sigma) = (6, 40, 0.5);
//! let opts = SynthOptions::seeded(7)
//!     .with_views(views)
//!     .with_points(points)
//!     .with_noise(Noise::Gaussian { sigma });
//! let scene = generate(Protocol::Circular, &opts).unwrap();
//! let cameras: Vec<_> = scene.cameras.iter().map(|c| c.projection()).collect();
//!
//! // The true cameras' fundamental matrix satisfies x_1ᵀ F_10 x_0 = 0 on the noise-free tracks.
//! let f = JointImage::new(&cameras).fundamental(0, 1);
//! for j in 0..points {
//!     let (x0, x1) = (scene.clean.get_hom(0, j).unwrap(), scene.clean.get_hom(1, j).unwrap());
//!     assert!(x1.dot(&(f * x0)).abs() < 1e-9 * f.norm() * x0.norm() * x1.norm());
//! }
//!
//! // Triangulate the noisy tracks; the residual is that of a fit of 3 parameters per point.
//! let found = triangulate_tracks(&cameras, &scene.tracks, &TriangulateOptions::default()).unwrap();
//! let xs: Vec<_> = found.iter().map(|p| p.as_ref().map(|t| t.x)).collect();
//! let cams: Vec<_> = cameras.iter().copied().map(Some).collect();
//! let stats = reprojection_stats_of(&cams, &xs, &scene.tracks).unwrap();
//! let floor = ml_residual_floor(sigma, 3 * points, projective_measurements(stats.observations));
//! assert!((stats.normalized_cost_px / floor - 1.0).abs() < 0.2, "{stats:?}");
//! ```
#![warn(missing_docs)]

pub mod bundle;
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
#[cfg(any(test, feature = "test-support"))]
pub mod testing;
pub mod tracks;
pub mod triangulate;

pub use error::{Location, MvgError, Result};
pub use reconstruction::{Frame, Reconstruction, ViewCamera};
pub use tracks::Tracks;
