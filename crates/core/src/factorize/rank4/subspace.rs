//! The randomized subspace iteration of [`super::Rank4Method::Subspace`]: the top `k`
//! singular triplets of `W` (`rows × cols`, column-major) from a few passes over `W`.
//!
//! ```text
//!   Q ← orth(W Ω)                                   (start block Ω, cols × k)
//!   pass p = 0, 1, …:
//!     if p < q and no Ritz values could stop the iteration at p:
//!         Q ← orth(W (Wᵀ Q))                         (one pass over W)
//!     else:
//!         Z = Wᵀ Q and ‖(I − Q Qᵀ) W‖_F²             (one pass over W)
//!         Z = Q_b R,  R = U_r S V_rᵀ                 (k × k)
//!         stop if p = q or the Ritz values S predict an excess ≤ SUBSPACE_TOLERANCE
//!         Q ← orth(W Q_b)                            (one pass over W)
//! ```
//!
//! `orth(W Wᵀ Q)` has the span of `orth(W orth(Wᵀ Q))`, and in exact arithmetic classical
//! Gram–Schmidt gives both the same `Q` (with `Wᵀ Q = Q_b R`, `W Q_b = (W Wᵀ Q) R⁻¹`, and
//! `R⁻¹` is upper triangular with a positive diagonal): one pass over `W` instead of two, at
//! the price of forming `W Wᵀ Q`, whose columns spread like `σ_i²` instead of `σ_i`. That loses nothing that matters here: the top four
//! directions come out to about `ε (σ1/σ4)²`, far below what the residual (second order in
//! that error) can see, and the last pass, which gives the Ritz values and the factors, is the
//! plain `Wᵀ Q`. The Ritz values of the noise tail (`s_5, …`, the estimate of `σ5`) keep
//! more of the rounding: on a spectrum spread over `10⁴` they move by about `10⁻⁸` (relative)
//! with the rounding of the basis, which is far below their use as an estimate. The fused
//! pass is used only where the stopping rule could not stop anyway
//! (at `p = 0` its prediction is about `3/N` whatever the Ritz values).
//!
//! The residual of the factorization comes with the last pass: with `U_4 ⊂ span Q`,
//! `W − U_4 U_4ᵀ W = (I − Q Qᵀ) W + (Q Qᵀ − U_4 U_4ᵀ) W`, two orthogonal parts, so
//! `‖W − P X‖_F² = ‖(I − Q Qᵀ) W‖_F² + Σ_{i>4} s_i²`. The first sum is taken over the formed
//! entries `w_rc − Σ_j q_rj z_cj`, so a residual far below `‖W‖_F` keeps its relative
//! accuracy, and the second is exact in the `k × k` SVD.
//!
//! Scale: with `s` a power of two near `1/‖W‖_F` (so that scaling by it is exact), `W Wᵀ Q`
//! is formed as `W (s Wᵀ Q)` when `‖W‖_F ≥ 1` (entries at most `‖W‖_F`) and as
//! `W (s² Wᵀ Q)` below (entries of order `(σ_i/σ_1)²`, where `σ_i²/‖W‖_F` would underflow),
//! and the complement's sum of squares is taken over `s W − s Q Z`; the first pass's `‖W‖_F²`
//! is a plain sum, which the caller replaces by a scaled norm when it leaves the range.
//!
//! Determinism: the passes cut the columns of `W` into the fixed parts of [`parts`], run the
//! parts in parallel with sequential faer kernels, and add the parts' sums in part order.

use super::{parts, predicted_excess, seq_thin_svd, RANK, START_SEED, SUBSPACE_TOLERANCE};
use crate::error::Result;
use crate::linalg::{dot, norm2};
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatMut, MatRef, Par};
use multiversion::multiversion;
use nalgebra::DMatrix;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;

/// Entries of the start block drawn from one stream of the seeded generator (the chunks are
/// drawn in parallel).
const START_CHUNK: usize = 2048;

/// A packed column-major `len × k` panel: each of its `k` columns is one contiguous slice, so
/// that the Gram–Schmidt passes and the kernels run down plain slices.
#[derive(Debug, Clone)]
struct Panel {
    len: usize,
    k: usize,
    data: Vec<f64>,
}

impl Panel {
    fn zeros(len: usize, k: usize) -> Self {
        Panel {
            len,
            k,
            data: vec![0.0; len * k],
        }
    }

    fn as_mat(&self) -> MatRef<'_, f64> {
        MatRef::from_column_major_slice(&self.data, self.len, self.k)
    }
}

/// `A B` with faer's sequential kernel (small products of the panels with `k × k` factors).
fn product(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    let mut out = Mat::<f64>::zeros(a.nrows(), b.ncols());
    matmul(out.as_mut(), Accum::Replace, a, b, 1.0, Par::Seq);
    out
}

/// The top `k` singular triplets found by [`subspace_svd`], with what the passes measured.
pub(super) struct RitzTriplets {
    /// `rows × k`.
    pub u: Mat<f64>,
    /// The Ritz values, decreasing.
    pub s: Vec<f64>,
    /// `cols × k`.
    pub v: Mat<f64>,
    /// Power iterations run.
    pub passes: usize,
    /// `‖W − U_4 diag(s_1..s_4) V_4ᵀ‖_F` (module documentation); not finite when the sums
    /// could not be formed.
    pub residual_fro: f64,
    /// `‖W‖_F`, as `norm` gave it.
    pub w_fro: f64,
}

/// `W` as the passes read it: column-major `rows × cols`, and the power of two `scale` near
/// `1/‖W‖_F` by which the quadratic passes multiply it.
#[derive(Clone, Copy)]
pub(super) struct Columns<'a> {
    data: &'a [f64],
    rows: usize,
    cols: usize,
    scale: f64,
}

impl<'a> Columns<'a> {
    /// `data` column-major `rows × cols`, at unit scale until [`Columns::scaled_by_norm`].
    pub fn new(data: &'a [f64], rows: usize, cols: usize) -> Self {
        debug_assert_eq!(data.len(), rows * cols);
        Columns {
            data,
            rows,
            cols,
            scale: 1.0,
        }
    }

    /// The passes' scale set for `‖W‖_F = w_fro`: the power of two `s` with
    /// `s w_fro ∈ (1/2, 1]` (so that scaling by it changes no digit of the products and
    /// `s σ_1² ≤ ‖W‖_F` cannot overflow), within the normal range of exponents.
    fn scaled_by_norm(self, w_fro: f64) -> Self {
        let exponent = if w_fro > 0.0 && w_fro.is_finite() {
            (-w_fro.log2().ceil()).clamp(-1022.0, 1023.0) as i32
        } else {
            0
        };
        Columns {
            scale: 2f64.powi(exponent),
            ..self
        }
    }

    /// The columns `[start, end)` of `W`.
    fn part(&self, (start, end): (usize, usize)) -> MatRef<'a, f64> {
        MatRef::from_column_major_slice(
            &self.data[start * self.rows..end * self.rows],
            self.rows,
            end - start,
        )
    }
}

/// The start block: `cols × k` standard normal, filled column-major in fixed chunks, chunk
/// `c` from stream `c` of the seeded generator, in parallel; it depends only on `(cols, k)`.
fn start_block(cols: usize, k: usize) -> Panel {
    let mut omega = Panel::zeros(cols, k);
    omega
        .data
        .par_chunks_mut(START_CHUNK)
        .enumerate()
        .for_each(|(c, chunk)| {
            let mut rng = ChaCha8Rng::seed_from_u64(START_SEED);
            rng.set_stream(c as u64);
            chunk
                .iter_mut()
                .for_each(|v| *v = rng.sample(StandardNormal));
        });
    omega
}

/// Whether the stopping rule could stop after `passes` power iterations for any Ritz values
/// (its most favourable case is `s_5 = 0`), for `k` columns and `n = min(rows, cols)`.
fn may_stop(passes: usize, n: usize, k: usize) -> bool {
    k > RANK && predicted_excess(&[1.0, 1.0, 1.0, 1.0, 0.0], passes, n) <= SUBSPACE_TOLERANCE
}

/// Randomized subspace iteration for the top `k` singular triplets of `W` (module
/// documentation), with at most `power_iterations` passes. The first pass over `W` also sums
/// its squares; `norm` turns that sum into `‖W‖_F` (or refuses `W`, ending the iteration
/// with its error) before the passes that need the scale.
pub(super) fn subspace_svd(
    w: Columns<'_>,
    k: usize,
    power_iterations: usize,
    norm: impl FnOnce(f64) -> Result<f64>,
) -> Result<RitzTriplets> {
    let n = w.rows.min(w.cols);
    let k = k.min(n);
    let bounds = parts(w.cols);
    let (mut q, sq) = times(w, &bounds, &start_block(w.cols, k), true);
    let w_fro = norm(sq)?;
    let w = w.scaled_by_norm(w_fro);
    gram_schmidt_qr(&mut q);
    let mut passes = 0;
    loop {
        if passes < power_iterations && !may_stop(passes, n, k) {
            q = times_transpose_product(w, &bounds, &q);
            gram_schmidt_qr(&mut q);
            passes += 1;
            continue;
        }
        // W ≈ Q B with Bᵀ = Wᵀ Q = Q_b R and R = U_r S V_rᵀ (k × k), so W ≈ (Q V_r) S (Q_b U_r)ᵀ:
        // the SVD of the thin Bᵀ without squaring its singular values.
        let (mut qb, complement_sq) = transpose_times(w, &bounds, &q);
        let r = gram_schmidt_qr(&mut qb);
        // R carries the scale of W; its SVD is taken at unit scale (faer's iteration does not
        // converge at the extremes of the exponent range) and the singular values scaled back.
        let scale = r.amax();
        let unit = if scale > 0.0 && scale.is_finite() {
            &r / scale
        } else {
            r.clone()
        };
        let (ur, mut s, vr) = seq_thin_svd(MatRef::from_column_major_slice(unit.as_slice(), k, k))?;
        if scale > 0.0 && scale.is_finite() {
            s.iter_mut().for_each(|v| *v *= scale);
        }
        if passes == power_iterations || predicted_excess(&s, passes, n) <= SUBSPACE_TOLERANCE {
            let tail_sq: f64 = s.iter().skip(RANK).map(|v| (v * w.scale).powi(2)).sum();
            return Ok(RitzTriplets {
                u: product(q.as_mat(), vr.as_ref()),
                v: product(qb.as_mat(), ur.as_ref()),
                s,
                passes,
                residual_fro: (complement_sq + tail_sq).sqrt() / w.scale,
                w_fro,
            });
        }
        // The same product starts the next pass: orth(W Z) = orth(W Q_b).
        q = times(w, &bounds, &qb, false).0;
        gram_schmidt_qr(&mut q);
        passes += 1;
    }
}

/// The parts' `rows × k` partial sums added in part order.
fn sum_parts(partial: impl IntoIterator<Item = Mat<f64>>) -> Panel {
    let mut partial = partial.into_iter();
    let mut acc = partial.next().expect("at least one column part");
    for part in partial {
        acc += part;
    }
    let (len, k) = acc.shape();
    let mut p = Panel::zeros(len, k);
    for (j, col) in p.data.chunks_exact_mut(len).enumerate() {
        col.iter_mut()
            .enumerate()
            .for_each(|(i, v)| *v = acc[(i, j)]);
    }
    p
}

/// Columns of `W` per block of the residual sums in [`transpose_times`] (the formed
/// differences of one block stay in the cache).
const RESIDUAL_BLOCK: usize = 128;

/// `W Z` (`rows × k`) for `Z` `cols × k`; with `norm`, also `‖W‖_F²` by the plain sum of
/// squares of each part while it is in the cache (parts in order).
fn times(w: Columns<'_>, bounds: &[(usize, usize)], z: &Panel, norm: bool) -> (Panel, f64) {
    let zm = z.as_mat();
    let partial: Vec<(Mat<f64>, f64)> = bounds
        .par_iter()
        .map(|&(s, e)| {
            let part = w.part((s, e));
            let y = product(part, zm.subrows(s, e - s));
            let sq = if norm { part.squared_norm_l2() } else { 0.0 };
            (y, sq)
        })
        .collect();
    let sq = partial.iter().map(|(_, sq)| sq).sum();
    (sum_parts(partial.into_iter().map(|(y, _)| y)), sq)
}

/// `W Wᵀ Q` times `s = w.scale` for `‖W‖_F ≥ 1`, times `s²` below (module documentation), in
/// one pass over `W`: each part's `W_partᵀ Q` is taken back through the part while it is in
/// the cache.
fn times_transpose_product(w: Columns<'_>, bounds: &[(usize, usize)], q: &Panel) -> Panel {
    let qt = q.as_mat().transpose();
    let partial = bounds
        .par_iter()
        .map(|&(s, e)| {
            let part = w.part((s, e));
            // `Qᵀ W_part` (k × len), so that faer reads the part down its contiguous columns.
            // Scaled before the second product, so that no intermediate leaves the range; twice
            // (two exact products, s² itself may not be representable) for a small W.
            let mut zt = product(qt, part);
            let twice = w.scale > 1.0;
            for j in 0..zt.ncols() {
                for i in 0..zt.nrows() {
                    let v = zt[(i, j)] * w.scale;
                    zt[(i, j)] = if twice { v * w.scale } else { v };
                }
            }
            product(part, zt.transpose())
        })
        .collect::<Vec<_>>();
    sum_parts(partial)
}

/// `Z = Wᵀ Q` (`cols × k`) and `‖(I − Q Qᵀ) W‖_F²` times the square of `w.scale`, in one
/// pass over `W`: each part gives its own rows of `Z`, and the differences `W_b − Q Z_bᵀ` are
/// formed block by block of [`RESIDUAL_BLOCK`] columns and summed in order.
fn transpose_times(w: Columns<'_>, bounds: &[(usize, usize)], q: &Panel) -> (Panel, f64) {
    let (qm, qt) = (q.as_mat(), q.as_mat().transpose());
    let partial: Vec<(Mat<f64>, f64)> = bounds
        .par_iter()
        .map(|&(s, e)| {
            let part = w.part((s, e));
            let zt = product(qt, part);
            let cols = &w.data[s * w.rows..e * w.rows];
            let mut diff = vec![0.0; w.rows * RESIDUAL_BLOCK.min(e - s)];
            let mut sq = 0.0;
            for (b, block) in cols.chunks(RESIDUAL_BLOCK * w.rows).enumerate() {
                let len = block.len() / w.rows;
                // s (W_b − Q Z_bᵀ) as s W_b − s Q Z_bᵀ: the power of two scales exactly.
                let d = &mut diff[..block.len()];
                d.iter_mut().zip(block).for_each(|(v, x)| *v = x * w.scale);
                matmul(
                    MatMut::from_column_major_slice_mut(d, w.rows, len),
                    Accum::Add,
                    qm,
                    zt.as_ref().subcols(b * RESIDUAL_BLOCK, len),
                    -w.scale,
                    Par::Seq,
                );
                sq += MatRef::from_column_major_slice(d, w.rows, len).squared_norm_l2();
            }
            (zt, sq)
        })
        .collect();
    let mut out = Panel::zeros(w.cols, q.k);
    let mut sq = 0.0;
    for (&(s, e), (zt, part_sq)) in bounds.iter().zip(&partial) {
        for (j, col) in out.data.chunks_exact_mut(w.cols).enumerate() {
            col[s..e]
                .iter_mut()
                .enumerate()
                .for_each(|(c, v)| *v = zt[(j, c)]);
        }
        sq += part_sq;
    }
    (out, sq)
}

/// Thin QR `A = Q R` of a panel by classical Gram–Schmidt with reorthogonalization (two
/// passes, the coefficients of both accumulated into `R`, `k × k` upper triangular). A column
/// whose remaining norm is lost in rounding (below `k ε` times its original norm) leaves a zero
/// column in `Q` and its remaining norm on the diagonal of `R`, so that `Q R` reproduces `A` to
/// rounding and the nonzero columns of `Q` stay orthonormal (`Q Qᵀ` is an orthogonal
/// projector).
#[multiversion(targets("x86_64+avx2+fma"))]
fn gram_schmidt_qr(a: &mut Panel) -> DMatrix<f64> {
    let (rows, k) = (a.len, a.k);
    let mut r = DMatrix::<f64>::zeros(k, k);
    for j in 0..k {
        let (done, rest) = a.data.split_at_mut(j * rows);
        let col = &mut rest[..rows];
        let original = norm2(col);
        for _pass in 0..2 {
            for (i, qi) in done.chunks_exact(rows).enumerate() {
                let c = dot(qi, col);
                r[(i, j)] += c;
                col.iter_mut().zip(qi).for_each(|(v, q)| *v -= c * q);
            }
        }
        let norm = norm2(col);
        r[(j, j)] = norm;
        let scale = if norm > k as f64 * f64::EPSILON * original && norm > 0.0 {
            1.0 / norm
        } else {
            0.0
        };
        col.iter_mut().for_each(|v| *v *= scale);
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stopping_is_impossible_before_the_first_power_iteration() {
        assert!(!may_stop(0, 150, 8));
        assert!(may_stop(1, 150, 8));
        assert!(!may_stop(1, 150, 4), "without a fifth Ritz value");
    }
}
