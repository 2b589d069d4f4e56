//! Rank-4 factorization `W ≈ P X` of a rescaled measurement matrix.
//!
//! For `W` (`3m × n`) with singular value decomposition `W = Σ_i σ_i u_i v_iᵀ`
//! (`σ1 ≥ σ2 ≥ … ≥ 0`), the best rank-4 approximation in the Frobenius norm is
//! `W_4 = U_4 Σ_4 V_4ᵀ` (Eckart–Young), with residual `‖W − W_4‖_F = (Σ_{i>4} σ_i²)^{1/2}`.
//! The singular values are split evenly between the factors,
//!
//! ```text
//!   P = U_4 Σ_4^{1/2}   (3m × 4),      X = Σ_4^{1/2} V_4ᵀ   (4 × n),
//! ```
//!
//! so that `PᵀP = X Xᵀ = Σ_4`: neither the cameras nor the points are favoured, which is the
//! neutral starting point for the later balancing and depth iterations. The sign of each
//! singular pair is fixed so that the entry of largest magnitude of `u_i` (the first one on
//! ties) is positive; the factorization is otherwise unique up to rotations within repeated
//! singular values.
//!
//! Two methods compute it:
//!
//! - [`Rank4Method::Svd`]: faer's thin SVD of `W`, `O(m n min(3m, n))`, exact to rounding.
//! - [`Rank4Method::Subspace`]: a randomized subspace (block power) iteration in the spirit of
//!   the fixed-rank method of Triggs (CVPR'96): with `k = 4 + oversampling` columns and a
//!   fixed, seeded Gaussian start block `Ω` (`n × k`),
//!
//!   ```text
//!     Q ← orth(W Ω);   repeat q times:  Q ← orth(W orth(Wᵀ Q));
//!     Bᵀ = Wᵀ Q  (n × k),   Bᵀ = Ũ S Ṽᵀ  (thin SVD, O(n k²)),
//!     W ≈ Q B = (Q Ṽ) S Ũᵀ,
//!   ```
//!
//!   `O(m n k)` in all (the `subspace` module).
//!   The iteration stops before `q` passes once the Ritz values predict a residual within
//!   [`SUBSPACE_TOLERANCE`] (relative) of the optimum, as below; a measurement matrix with
//!   `σ4/σ5` near 200, as in a 50-view scene with 1 px noise, stops after one pass.
//!   The `k` values in `S` are Ritz values: by interlacing `s_i ≤ σ_i`, and they converge to
//!   `σ_i` at the rate `(σ_{k+1}/σ_i)^{2q+1}`. The fifth one is the estimate of `σ5`.
//!
//! Accuracy of the subspace method. `P X = U_4 U_4ᵀ W` is an orthogonal projection of `W`,
//! so its residual is `‖W − P X‖_F² = ‖W‖_F² − Σ_{i≤4} s_i²` and exceeds the optimum by
//! `Σ_{i≤4} (σ_i² − s_i²)`, which decays like `(σ_{k+1}/σ_4)^{4q+2}`. For a measurement
//! matrix close to rank 4 (`σ4/σ5` in the tens or more, which is what the factorization
//! method needs anyway) this is far below rounding after two power iterations:
//! on a 30×200 random rank-4 matrix with `10⁻³` Gaussian noise (`σ4/σ5 ≈ 1.1·10³`,
//! `σ1/σ4 ≈ 1.5`) the subspace residual equals the SVD optimum to `−1.6·10⁻¹⁵` relative
//! (rounding), `σ1/σ4` agrees to the last bit, and `P X` agrees with the SVD's to
//! `10⁻¹²·‖W − W_4‖_F`; the tests assert `10⁻¹²`. The Ritz estimate of `σ5` is less
//! accurate: the noise tail is flat, so the `k` start directions capture only part of it and
//! `s_5` underestimates `σ5` (by 3.5% on that matrix with the default oversampling; the
//! tests allow 15%); `σ4/σ5` from the subspace method is therefore a slight upper estimate.
//!
//! Determinism: the start block comes from a fixed-seed ChaCha generator and every product
//! and decomposition runs with faer's sequential kernels, so the result is bit-identical for
//! any number of threads.

use crate::error::{MvgError, Result};
use crate::linalg::thin_svd;
use subspace::subspace_svd;

mod subspace;
use faer::{Mat, MatRef};

/// The target rank of projective factorization.
pub const RANK: usize = 4;

/// Most power iterations of the subspace method chosen by [`Rank4Method::Auto`] (it stops
/// earlier at [`SUBSPACE_TOLERANCE`]).
pub const DEFAULT_POWER_ITERATIONS: usize = 2;

/// The subspace method stops its power iterations early once the predicted relative excess
/// of `‖W − P X‖_F` over the SVD optimum is at most this.
pub const SUBSPACE_TOLERANCE: f64 = 1e-10;

/// Extra columns beyond the rank of the subspace method chosen by [`Rank4Method::Auto`].
pub const DEFAULT_OVERSAMPLING: usize = 4;

/// [`Rank4Method::Auto`] uses the SVD when `min(3m, n)` is at most this, the subspace method
/// above it.
///
/// The SVD costs about `c_svd · 3m · n · min(3m, n)` and the subspace method about
/// `c_mul · (2 q + 2) · 3m · n · k` (`k = 8`, `q` power iterations run; the `subspace`
/// module). The threshold is an accuracy choice: near the crossover the exact, optimal SVD is
/// preferred, since there the subspace method's two power iterations may fall short of
/// [`SUBSPACE_TOLERANCE`] when `σ4/σ5` is small (forward motion). Far above it the subspace
/// method pays for itself: on 50 views × 2000 points (`W` 150 × 2000) the whole
/// [`crate::factorize::factorize`] takes 2.2× as long with the SVD (A/B medians, one run).
pub const AUTO_SVD_MAX_MIN_DIM: usize = 48;

/// Seed of the subspace method's Gaussian start block (fixed, so results are reproducible).
pub const START_SEED: u64 = 0x5354_5249_4747_5331;

/// How to compute the rank-4 factorization.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Rank4Method {
    /// [`Rank4Method::Svd`] when `min(3m, n) ≤ AUTO_SVD_MAX_MIN_DIM`, otherwise
    /// [`Rank4Method::Subspace`] with [`DEFAULT_POWER_ITERATIONS`] and
    /// [`DEFAULT_OVERSAMPLING`].
    #[default]
    Auto,
    /// Exact thin SVD of `W` (faer), `O(m n min(3m, n))`.
    Svd,
    /// Randomized subspace iteration with `k = 4 + oversampling` columns (`k` is capped at
    /// `min(3m, n)`; `oversampling` is raised to at least 1 so that `σ5` is estimated) and
    /// at most `power_iterations` power iterations (each a product with `Wᵀ` then `W`);
    /// `O(m n k (2 q + 2))` operations in at most `max(2 q + 1, 2)` passes over `W` (module
    /// documentation).
    Subspace {
        /// Most power iterations `q` (each a product with `Wᵀ` and one with `W`); fewer
        /// are run once the predicted excess of the residual is at most
        /// [`SUBSPACE_TOLERANCE`].
        power_iterations: usize,
        /// Number `k − 4` of extra columns carried beyond the rank.
        oversampling: usize,
    },
}

impl Rank4Method {
    /// The subspace method with the default parameters.
    pub const fn subspace_default() -> Self {
        Rank4Method::Subspace {
            power_iterations: DEFAULT_POWER_ITERATIONS,
            oversampling: DEFAULT_OVERSAMPLING,
        }
    }

    /// The concrete method [`Rank4Method::Auto`] resolves to for a `rows × cols` matrix (other
    /// methods are returned unchanged).
    pub fn resolve(self, rows: usize, cols: usize) -> Self {
        match self {
            Rank4Method::Auto if rows.min(cols) <= AUTO_SVD_MAX_MIN_DIM => Rank4Method::Svd,
            Rank4Method::Auto => Self::subspace_default(),
            other => other,
        }
    }
}

/// A rank-4 factorization `W ≈ P X`, with `P = U_4 Σ_4^{1/2}` and `X = Σ_4^{1/2} V_4ᵀ`.
#[derive(Debug, Clone)]
pub struct Rank4 {
    /// Stacked cameras `P` (`3m × 4`): rows `3i..3i+3` are view `i`'s 3×4 projection.
    pub p: Mat<f64>,
    /// Points `X` (`4 × n`): column `p` is point `p`'s homogeneous 4-vector.
    pub x: Mat<f64>,
    /// Singular values in decreasing order: all `min(3m, n)` of them for the SVD, the `k`
    /// Ritz values (lower bounds, `s_i ≤ σ_i`) for the subspace method. At least 5 whenever
    /// `min(3m, n) ≥ 5`.
    pub singular_values: Vec<f64>,
    /// The method actually used (never [`Rank4Method::Auto`]; oversampling as applied, and
    /// for the subspace method the power iterations actually run).
    pub method_used: Rank4Method,
    /// Residual `‖W − P X‖_F`, from `W − P X` formed entry by entry (no cancellation): for the
    /// SVD the optimum `(Σ_{i>4} σ_i²)^{1/2}`, for the subspace method above it by the amount
    /// described in the module documentation.
    pub residual_fro: f64,
    /// `‖W‖_F`, to put [`Rank4::residual_fro`] on a relative scale.
    pub w_fro: f64,
}

impl Rank4 {
    /// `σ1/σ4`: how well conditioned the recovered projective frame is (small is good; the
    /// Sturm–Triggs experiments see values below 2 on well-balanced data).
    pub fn conditioning(&self) -> f64 {
        self.singular_values[0] / self.singular_values[RANK - 1]
    }

    /// `σ4/σ5`: how close `W` is to rank 4 (large is good; it should be large compared with
    /// [`Rank4::conditioning`]). `+∞` when `σ5` is zero or not available (`min(3m, n) = 4`).
    /// From the subspace method `σ5` is a Ritz lower bound, so this is an upper estimate.
    pub fn rank_gap(&self) -> f64 {
        match self.singular_values.get(RANK) {
            Some(&s5) if s5 > 0.0 => self.singular_values[RANK - 1] / s5,
            _ => f64::INFINITY,
        }
    }

    /// `‖W − P X‖_F / ‖W‖_F`.
    pub fn relative_residual(&self) -> f64 {
        self.residual_fro / self.w_fro
    }
}

/// Factorize the rescaled measurement matrix `W` (`3m × n`, `m ≥ 2`, `n ≥ 4`) as `W ≈ P X`
/// with `P` `3m × 4` and `X` `4 × n`, the best rank-4 approximation (exactly for
/// [`Rank4Method::Svd`], to the accuracy stated in the module documentation for
/// [`Rank4Method::Subspace`]).
///
/// Errors: [`MvgError::InvalidInput`] when the row count is not a positive multiple of 3,
/// `3m < 4`, `n < 4`, or an entry is not finite; [`MvgError::Degenerate`] when `W` has
/// numerical rank below 4, `σ4 ≤ max(3m, n) · ε · σ1` (including `W = 0`), or the SVD fails
/// to converge.
pub fn rank4_factorize(w: MatRef<'_, f64>, method: Rank4Method) -> Result<Rank4> {
    let (rows, cols) = w.shape();
    if rows == 0 || rows % 3 != 0 {
        return Err(MvgError::argument(
            "w",
            format!("expected 3m rows (m views), got {rows}"),
        ));
    }
    if rows < RANK || cols < RANK {
        return Err(MvgError::argument(
            "w",
            format!("a rank-4 factorization needs at least 2 views and 4 points, got a {rows}×{cols} matrix"),
        ));
    }
    // The norm is finite whenever every entry is (unless the norm itself leaves the range);
    // the bad entry is looked for only then.
    let w_fro = frobenius(w);
    if !w_fro.is_finite() {
        let bad = (0..cols)
            .flat_map(|c| (0..rows).map(move |r| (r, c)))
            .find(|&(r, c)| !w[(r, c)].is_finite());
        return Err(match bad {
            Some((r, c)) => MvgError::argument("w", format!("entry ({r}, {c}) is not finite")),
            None => MvgError::argument(
                "w",
                "its Frobenius norm exceeds the floating-point range: rescale it",
            ),
        });
    }
    let method_used = match method.resolve(rows, cols) {
        Rank4Method::Subspace {
            power_iterations,
            oversampling,
        } => Rank4Method::Subspace {
            power_iterations,
            oversampling: oversampling.max(1),
        },
        other => other,
    };
    let (u, s, v, method_used) = match method_used {
        Rank4Method::Subspace {
            power_iterations,
            oversampling,
        } => {
            let r = subspace_svd(w, w_fro, RANK + oversampling, power_iterations)?;
            let used = Rank4Method::Subspace {
                power_iterations: r.passes,
                oversampling,
            };
            (r.u, r.s, r.v, used)
        }
        _ => {
            let (u, s, v) = thin_svd(w)?;
            (u, s, v, method_used)
        }
    };
    let tol = rows.max(cols) as f64 * f64::EPSILON;
    if s[0] <= 0.0 || s[RANK - 1] <= tol * s[0] {
        return Err(MvgError::degenerate(
            format!(
                "the measurement matrix has numerical rank below 4 (σ4/σ1 = {:.1e})",
                if s[0] > 0.0 { s[RANK - 1] / s[0] } else { 0.0 }
            ),
            "use at least 2 views of 5 or more points not all on one plane, with nonzero projective depths",
        ));
    }
    let (p, x) = split(u.as_ref(), &s, v.as_ref(), RANK);
    let residual_fro = residual(w, &p, &x, w_fro);
    Ok(Rank4 {
        p,
        x,
        singular_values: s,
        method_used,
        residual_fro,
        w_fro,
    })
}

/// `‖W − P X‖_F` with every entry `w_rc − Σ_k p_rk x_kc` formed before it is squared, so that
/// a residual far below `‖W‖_F` keeps its relative accuracy; the squares are of the entries
/// over `‖W‖_F = w_fro`, so that they cannot leave the exponent range. One pass over `W`, the
/// squares summed per row (an update of independent sums, which vectorizes), the rows added
/// at the end.
fn residual(w: MatRef<'_, f64>, p: &Mat<f64>, x: &Mat<f64>, w_fro: f64) -> f64 {
    let owned;
    let w = if w.row_stride() == 1 {
        w
    } else {
        owned = w.to_owned();
        owned.as_ref()
    };
    let scale = 1.0 / w_fro;
    let [p0, p1, p2, p3]: [&[f64]; RANK] = std::array::from_fn(|k| p.col_as_slice(k));
    let mut sq = vec![0.0; w.nrows()];
    for c in 0..w.ncols() {
        let [x0, x1, x2, x3]: [f64; RANK] = std::array::from_fn(|k| x[(k, c)] * scale);
        let wc = w
            .col(c)
            .try_as_col_major()
            .expect("unit row stride")
            .as_slice();
        let rows = sq.iter_mut().zip(wc).zip(p0).zip(p1).zip(p2.iter().zip(p3));
        for ((((s, wv), a0), a1), (a2, a3)) in rows {
            let e = wv * scale - (a0 * x0 + a1 * x1 + a2 * x2 + a3 * x3);
            *s += e * e;
        }
    }
    sq.iter().sum::<f64>().sqrt() * w_fro
}

/// `‖A‖_F` as the root of the plain sum of squares, or by faer's scaled norm when the squares
/// leave the range where they keep their precision (above `10⁻²⁵⁰`, finite).
fn frobenius(a: MatRef<'_, f64>) -> f64 {
    let sq = a.squared_norm_l2();
    if sq.is_finite() && sq > 1e-250 {
        sq.sqrt()
    } else {
        a.norm_l2()
    }
}

/// The relative excess of `‖W − P X‖_F` over the optimum that the subspace method's next
/// stop would leave, predicted from the Ritz values `s` after `passes` power iterations (`N =
/// min(rows, cols)`): with `ρ = σ_{k+1}/σ_4 ≤ σ_5/σ_4`, estimated as `ρ̂ = 1.25 s_5/s_4` (the
/// factor covers the Ritz underestimate of `σ_5`), the excess of the squared residual is at
/// most about `4 σ_4² ρ^{4q+2}` against an optimum of at least `(N − 4) σ_5²`, hence
/// `δ ≈ 2 · 1.25² ρ̂^{4q} / (N − 4)` for the residual itself. `+∞` (keep iterating) without
/// a fifth value or with `s_4 = 0`.
pub(super) fn predicted_excess(s: &[f64], passes: usize, n: usize) -> f64 {
    match (s.get(RANK - 1), s.get(RANK)) {
        (Some(&s4), Some(&s5)) if s4 > 0.0 && n > RANK => {
            let rho = (1.25 * s5 / s4).min(1.0);
            2.0 * 1.25 * 1.25 * rho.powi(4 * passes as i32) / (n - RANK) as f64
        }
        _ => f64::INFINITY,
    }
}

/// `P = U_r Σ_r^{1/2}`, `X = Σ_r^{1/2} V_rᵀ`, after fixing the sign of each pair so that the
/// largest-magnitude entry of `u_i` is positive.
fn split(u: MatRef<'_, f64>, s: &[f64], v: MatRef<'_, f64>, r: usize) -> (Mat<f64>, Mat<f64>) {
    let mut p = Mat::<f64>::zeros(u.nrows(), r);
    let mut x = Mat::<f64>::zeros(r, v.nrows());
    for i in 0..r {
        let mut best = 0;
        for j in 1..u.nrows() {
            if u[(j, i)].abs() > u[(best, i)].abs() {
                best = j;
            }
        }
        let root = s[i].sqrt();
        let f = if u[(best, i)] < 0.0 { -root } else { root };
        for j in 0..u.nrows() {
            p[(j, i)] = f * u[(j, i)];
        }
        for j in 0..v.nrows() {
            x[(i, j)] = f * v[(j, i)];
        }
    }
    (p, x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{assert_per_trial, same_for_thread_counts, THREAD_COUNTS};
    use nalgebra::DMatrix;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::StandardNormal;

    fn fact(w: &DMatrix<f64>, method: Rank4Method) -> Result<Rank4> {
        rank4_factorize(crate::linalg::to_faer(w).as_ref(), method)
    }

    fn na(a: &Mat<f64>) -> DMatrix<f64> {
        crate::linalg::from_faer(a.as_ref())
    }

    fn random(rng: &mut ChaCha8Rng, r: usize, c: usize) -> DMatrix<f64> {
        DMatrix::from_fn(r, c, |_, _| rng.random_range(-1.0..1.0))
    }

    /// A random `rows × cols` matrix of exact rank `rank` (up to rounding).
    fn low_rank(seed: u64, rows: usize, cols: usize, rank: usize) -> DMatrix<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        random(&mut rng, rows, rank) * random(&mut rng, rank, cols)
    }

    fn noisy(seed: u64, rows: usize, cols: usize, sigma: f64) -> DMatrix<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed + 1000);
        let noise = DMatrix::from_fn(rows, cols, |_, _| {
            sigma * rng.sample::<f64, _>(StandardNormal)
        });
        low_rank(seed, rows, cols, 4) + noise
    }

    const METHODS: [Rank4Method; 2] = [Rank4Method::Svd, Rank4Method::subspace_default()];

    #[test]
    fn subspace_residual_is_the_norm_of_the_formed_difference() {
        // The residual the subspace passes give on the way, ‖(I − QQᵀ)W‖² + Σ_{i>4} s_i²,
        // against ‖W − P X‖ formed entry by entry: at unit scale, with a residual far below
        // ‖W‖ (exact rank 4 plus 1e-9 noise), and at scales whose squares leave the exponent
        // range.
        for (rows, cols, sigma) in [(60, 700, 1e-3), (150, 2000, 0.1), (90, 300, 1e-9)] {
            let w = noisy(rows as u64, rows, cols, sigma);
            for scale in [1.0, 1e200, 1e-200] {
                let ws = &w * scale;
                let f = fact(&ws, Rank4Method::subspace_default()).unwrap();
                let formed = (&w - (&na(&f.p) / scale.sqrt()) * (&na(&f.x) / scale.sqrt())).norm();
                let tol = 1e-12 * formed + 64.0 * f64::EPSILON * w.norm();
                let got = f.residual_fro / scale;
                assert!(
                    (got - formed).abs() < tol,
                    "{rows}×{cols} σ {sigma} scale {scale:e}: {got} vs {formed}"
                );
                assert!(((f.w_fro / scale) / w.norm() - 1.0).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn ritz_values_and_residual_survive_extreme_scales_with_a_wide_spectrum() {
        // Singular values 1e4 … 1 and a 1e-4 noise floor: the fused pass's W WᵀQ spans 1e16
        // in magnitude, which must neither underflow (tiny W) nor overflow (huge W).
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let spread =
            DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1e4, 1e2, 10.0, 1.0]));
        let w = random(&mut rng, 150, 4) * spread * random(&mut rng, 4, 2000)
            + DMatrix::from_fn(150, 2000, |_, _| {
                1e-4 * rng.sample::<f64, _>(StandardNormal)
            });
        let base = fact(&w, Rank4Method::subspace_default()).unwrap();
        assert!(base.singular_values[4] > 0.0 && base.rank_gap().is_finite());
        for scale in [1e-200, 1e200, 1e300, 1e-300] {
            let f = fact(&(&w * scale), Rank4Method::subspace_default()).unwrap();
            // The four leading Ritz values to rounding; the noise tail's (a Ritz estimate of a
            // flat spectrum, sensitive to the rounding of the basis) and the residual closely.
            for (i, (a, b)) in f
                .singular_values
                .iter()
                .zip(&base.singular_values)
                .enumerate()
            {
                let tol = if i < RANK { 1e-13 } else { 1e-6 };
                let rel = (a / scale / b - 1.0).abs();
                assert!(rel < tol, "scale {scale:e}: s{i} {a:e} vs {b:e} ({rel:e})");
            }
            let r = f.residual_fro / scale / base.residual_fro - 1.0;
            assert!(r.abs() < 1e-10, "scale {scale:e}: residual {r:e}");
        }
    }

    #[test]
    fn overflowing_norm_of_finite_entries_is_named() {
        let w = DMatrix::from_element(60, 600, 1.5e307);
        for method in METHODS {
            let e = fact(&w, method).unwrap_err();
            assert!(
                e.to_string().contains("exceeds the floating-point range"),
                "{e}"
            );
        }
    }

    #[test]
    fn exact_rank4_is_recovered_by_both_methods() {
        let w = low_rank(1, 30, 200, 4);
        for method in METHODS {
            let f = fact(&w, method).unwrap();
            assert_eq!(na(&f.p).shape(), (30, 4));
            assert_eq!(na(&f.x).shape(), (4, 200));
            let err = (&w - &na(&f.p) * &na(&f.x)).norm() / w.norm();
            assert!(err < 1e-12, "{method:?}: ‖W − PX‖/‖W‖ = {err:e}");
            assert!(f.relative_residual() < 1e-12, "{method:?}");
            assert!(f.singular_values.len() >= 5);
            assert!(f.rank_gap() > 1e10, "{method:?}: σ4/σ5 = {}", f.rank_gap());
            // The singular values are split evenly: PᵀP = X Xᵀ = diag(σ1..σ4).
            let ptp = na(&f.p).transpose() * &na(&f.p);
            let xxt = &na(&f.x) * na(&f.x).transpose();
            for i in 0..4 {
                for j in 0..4 {
                    let want = if i == j { f.singular_values[i] } else { 0.0 };
                    let scale = f.singular_values[0];
                    assert!((ptp[(i, j)] - want).abs() < 1e-10 * scale);
                    assert!((xxt[(i, j)] - want).abs() < 1e-10 * scale);
                }
            }
        }
    }

    #[test]
    fn wide_and_tall_exact_inputs() {
        // Many columns, and more rows than columns.
        for (rows, cols) in [(9, 1000), (300, 40), (6, 4)] {
            let w = low_rank(2, rows, cols, 4);
            for method in METHODS {
                let f = fact(&w, method).unwrap();
                let err = (&w - &na(&f.p) * &na(&f.x)).norm() / w.norm();
                assert!(err < 1e-11, "{rows}×{cols} {method:?}: {err:e}");
            }
        }
    }

    #[test]
    fn noisy_rank4_subspace_matches_svd_optimum() {
        // Seeds 0..50 of a 30 × 200 rank-4 matrix with noise 10⁻³. Identities hold on every
        // seed; the randomized method's agreement with the SVD optimum is bounded per trial,
        // at most one trial of the 50 above each bound.
        let (mut excess, mut product, mut cond) = (vec![], vec![], vec![]);
        let (mut gap, mut factors) = (vec![], vec![]);
        for seed in 0..50 {
            let w = noisy(seed, 30, 200, 1e-3);
            let exact = fact(&w, Rank4Method::Svd).unwrap();
            let fast = fact(&w, Rank4Method::subspace_default()).unwrap();
            // The SVD residual is the Eckart–Young optimum.
            let tail: f64 = exact.singular_values[4..]
                .iter()
                .map(|s| s * s)
                .sum::<f64>()
                .sqrt();
            assert!(
                (exact.residual_fro - tail).abs() < 1e-9 * tail,
                "seed {seed}"
            );
            assert!(exact.rank_gap() > 100.0, "seed {seed}");
            // Ritz values are lower bounds of the singular values.
            for (s, t) in fast.singular_values.iter().zip(&exact.singular_values) {
                assert!(*s <= t * (1.0 + 1e-12), "seed {seed}");
            }
            // The projection P X of the subspace method is as good, to rounding.
            excess.push((fast.residual_fro / exact.residual_fro - 1.0).abs());
            let pxs = (&na(&fast.p) * &na(&fast.x)) - (&na(&exact.p) * &na(&exact.x));
            product.push(pxs.norm() / exact.residual_fro);
            // Conditioning agrees closely; the rank gap in order of magnitude (Ritz σ5 ≤ σ5,
            // so the ratio is at least 1).
            cond.push((fast.conditioning() / exact.conditioning() - 1.0).abs());
            gap.push(fast.rank_gap() / exact.rank_gap() - 1.0);
            // The factors themselves agree (distinct singular values, fixed signs).
            factors.push((&na(&fast.p) - &na(&exact.p)).norm() / na(&exact.p).norm());
        }
        assert_per_trial(&excess, 1e-12, 1, "subspace residual / SVD residual − 1");
        assert_per_trial(&product, 1e-6, 1, "P X difference / SVD residual");
        assert_per_trial(&cond, 1e-12, 1, "σ1/σ4 relative difference");
        assert_per_trial(&gap, 0.15, 1, "σ4/σ5 ratio subspace/SVD − 1");
        assert_per_trial(
            &factors,
            1e-6,
            1,
            "relative difference of the camera factors",
        );
    }

    #[test]
    fn auto_chooses_by_size() {
        assert_eq!(Rank4Method::Auto.resolve(30, 200), Rank4Method::Svd);
        assert_eq!(
            Rank4Method::Auto.resolve(300, 1000),
            Rank4Method::subspace_default()
        );
        let w = noisy(4, 90, 300, 1e-3);
        let f = fact(&w, Rank4Method::Auto).unwrap();
        match f.method_used {
            Rank4Method::Subspace {
                power_iterations,
                oversampling,
            } => assert!(
                power_iterations <= DEFAULT_POWER_ITERATIONS
                    && oversampling == DEFAULT_OVERSAMPLING
            ),
            other => panic!("{other:?}"),
        }
        let sub = fact(
            &w,
            Rank4Method::Subspace {
                power_iterations: 1,
                oversampling: 0,
            },
        )
        .unwrap();
        assert_eq!(
            sub.method_used,
            Rank4Method::Subspace {
                power_iterations: 1,
                oversampling: 1
            }
        );
        assert_eq!(sub.singular_values.len(), 5);
    }

    #[test]
    fn rank3_input_is_degenerate() {
        let w = low_rank(5, 30, 200, 3);
        for method in METHODS {
            let e = fact(&w, method).unwrap_err();
            assert!(e.is_degenerate(), "{method:?}: {e}");
        }
        let e = fact(&DMatrix::zeros(9, 10), Rank4Method::Svd).unwrap_err();
        assert!(e.is_degenerate());
    }

    #[test]
    fn norms_survive_extreme_scales() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let w = random(&mut rng, 30, 700);
        let base = fact(&w, Rank4Method::subspace_default()).unwrap();
        for scale in [1e200, 1e-200] {
            let f = fact(&(&w * scale), Rank4Method::subspace_default()).unwrap();
            assert!(f.w_fro.is_finite() && f.w_fro > 0.0);
            let rel = (f.relative_residual() - base.relative_residual()).abs();
            assert!(rel < 1e-12, "scale {scale}: {rel}");
        }
    }

    #[test]
    fn bad_input_is_an_argument_error() {
        let mut w = low_rank(6, 30, 200, 4);
        w[(7, 11)] = f64::NAN;
        for method in METHODS {
            let e = fact(&w, method).unwrap_err();
            assert!(matches!(e, MvgError::InvalidInput { .. }), "{e}");
            assert!(e.to_string().contains("(7, 11)"), "{e}");
        }
        for (r, c) in [(31, 200), (3, 200), (30, 3), (0, 5)] {
            let e = fact(&DMatrix::from_element(r, c, 1.0), Rank4Method::Auto).unwrap_err();
            assert!(matches!(e, MvgError::InvalidInput { .. }), "{r}×{c}: {e}");
        }
    }

    #[test]
    fn results_do_not_depend_on_thread_count() {
        // 1200 columns: eight column parts, so the parallel reduction is exercised.
        let w = noisy(7, 60, 1200, 1e-3);
        for method in METHODS {
            same_for_thread_counts(&THREAD_COUNTS, || {
                let r = fact(&w, method).unwrap();
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                let (p, x) = (na(&r.p), na(&r.x));
                (
                    bits(p.as_slice()),
                    bits(x.as_slice()),
                    bits(&r.singular_values),
                    r.residual_fro.to_bits(),
                )
            });
        }
    }
}
