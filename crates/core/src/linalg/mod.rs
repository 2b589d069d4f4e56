//! The one place where nalgebra and faer meet, and the null-space solves built on them.
//!
//! Small fixed-size objects live in nalgebra; systems whose size grows with the data are
//! solved with faer's thin SVD.

use crate::error::{MvgError, Result};
use nalgebra::{DMatrix, DVector};

mod smallest_eigenvector;
use smallest_eigenvector::certified_smallest_eigenvector;

/// Copy a nalgebra matrix into a faer matrix.
pub fn to_faer(a: &DMatrix<f64>) -> faer::Mat<f64> {
    faer::Mat::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)])
}

/// Copy a faer matrix into a nalgebra matrix.
pub fn from_faer(a: faer::MatRef<'_, f64>) -> DMatrix<f64> {
    DMatrix::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)])
}

/// `A B`, in parallel over fixed blocks of [`PRODUCT_BLOCK`] rows of the result (independent)
/// or, for a long inner dimension, of the inner index (partial products added in block order),
/// each block with faer's sequential kernel: the blocks depend on the shapes alone, so the
/// result does not depend on the number of threads (faer's own operators use its global
/// parallelism, which does not promise that).
pub fn product(a: faer::MatRef<'_, f64>, b: faer::MatRef<'_, f64>) -> faer::Mat<f64> {
    use faer::{linalg::matmul::matmul, Accum, Mat, Par};
    use rayon::prelude::*;
    let seq = |a: faer::MatRef<'_, f64>, b: faer::MatRef<'_, f64>| {
        let mut out = Mat::zeros(a.nrows(), b.ncols());
        matmul(out.as_mut(), Accum::Replace, a, b, 1.0, Par::Seq);
        out
    };
    let (rows, inner) = (a.nrows(), a.ncols());
    let blocks = |len: usize| -> Vec<(usize, usize)> {
        (0..len.div_ceil(PRODUCT_BLOCK))
            .map(|k| {
                (
                    k * PRODUCT_BLOCK,
                    PRODUCT_BLOCK.min(len - k * PRODUCT_BLOCK),
                )
            })
            .collect()
    };
    if rows >= 2 * PRODUCT_BLOCK {
        let parts: Vec<Mat<f64>> = blocks(rows)
            .par_iter()
            .map(|&(r, len)| seq(a.subrows(r, len), b))
            .collect();
        let mut out = Mat::zeros(rows, b.ncols());
        for (&(r, len), part) in blocks(rows).iter().zip(&parts) {
            out.as_mut().subrows_mut(r, len).copy_from(part);
        }
        out
    } else if inner >= 2 * PRODUCT_BLOCK {
        let parts: Vec<Mat<f64>> = blocks(inner)
            .par_iter()
            .map(|&(k, len)| seq(a.subcols(k, len), b.subrows(k, len)))
            .collect();
        let mut out = Mat::zeros(rows, b.ncols());
        for part in &parts {
            out += part;
        }
        out
    } else {
        seq(a, b)
    }
}

/// Rows (or inner indices) per block of [`product`].
pub const PRODUCT_BLOCK: usize = 256;

/// Thin SVD `A = U diag(s) Vᵀ` (faer, sequential kernels, so independent of the thread count),
/// singular values in decreasing order; `U` is `rows × k`, `V` is `cols × k`, `k = min(rows, cols)`.
///
/// Errors with [`MvgError::Degenerate`] when the iteration does not converge.
pub fn thin_svd(a: faer::MatRef<'_, f64>) -> Result<(faer::Mat<f64>, Vec<f64>, faer::Mat<f64>)> {
    use faer::diag::Diag;
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::svd::{self, ComputeSvdVectors};
    use faer::{Mat, Par};
    let (m, n) = a.shape();
    let size = m.min(n);
    let mut u = Mat::<f64>::zeros(m, size);
    let mut v = Mat::<f64>::zeros(n, size);
    let mut s = Diag::<f64>::zeros(size);
    let par = Par::Seq;
    let mut buf = MemBuffer::new(svd::svd_scratch::<f64>(
        m,
        n,
        ComputeSvdVectors::Thin,
        ComputeSvdVectors::Thin,
        par,
        Default::default(),
    ));
    svd::svd(
        a,
        s.as_mut(),
        Some(u.as_mut()),
        Some(v.as_mut()),
        par,
        MemStack::new(&mut buf),
        Default::default(),
    )
    .map_err(|_| {
        MvgError::degenerate(
            "the SVD did not converge",
            "check the matrix for extreme values and rescale it",
        )
    })?;
    let sv: Vec<f64> = (0..size).map(|i| s.column_vector()[i]).collect();
    Ok((u, sv, v))
}

/// The least-squares null vector of `A`: the unit right singular vector of the smallest
/// singular value, with all singular values in decreasing order.
///
/// A tall system (more rows than columns, the usual case: 2m × 4 triangulation, 2n × 12
/// resection) is first reduced to its `cols × cols` triangular factor by Householder QR —
/// faer's for large systems, nalgebra's for small ones — which has the same singular values
/// and right singular vectors; only that small factor goes through an SVD.
/// Errors with [`MvgError::Degenerate`] if the input is empty or not finite.
pub fn null_vector(a: &DMatrix<f64>) -> Result<(DVector<f64>, Vec<f64>)> {
    let (rows, cols) = a.shape();
    if rows == 0 || cols == 0 || !a.iter().all(|v| v.is_finite()) {
        return Err(MvgError::degenerate(
            "empty or non-finite linear system",
            "check the input for NaN or infinite values",
        ));
    }
    let square = if rows > cols {
        if rows > 64 {
            let qr = to_faer(a).qr();
            from_faer(qr.thin_R())
        } else {
            let r = a.clone().qr().r();
            r.rows(0, cols).into_owned()
        }
    } else {
        // Pad to square so that the full right singular basis exists when rows < cols.
        a.clone().resize_vertically(cols, 0.0)
    };
    let svd = square.svd(false, true);
    let vt = svd
        .v_t
        .ok_or_else(|| MvgError::degenerate("SVD failed", "check the input"))?;
    let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
    order.sort_by(|&i, &j| svd.singular_values[j].total_cmp(&svd.singular_values[i]));
    let sv: Vec<f64> = order.iter().map(|&i| svd.singular_values[i]).collect();
    let last = *order.last().expect("non-empty");
    Ok((vt.row(last).transpose(), sv))
}

/// Streaming least squares for a fixed number of unknowns `N`: rows are folded one at a time
/// into an `N × N` upper-triangular factor `R` by Givens rotations (`AᵀA = RᵀR` without ever
/// forming `AᵀA`), so a tall system costs `O(rows · N²)` and no allocation.
#[derive(Debug, Clone, Copy)]
pub struct TriangularAccumulator<const N: usize> {
    r: nalgebra::SMatrix<f64, N, N>,
}

impl<const N: usize> Default for TriangularAccumulator<N> {
    fn default() -> Self {
        Self {
            r: nalgebra::SMatrix::zeros(),
        }
    }
}

impl<const N: usize> TriangularAccumulator<N> {
    /// An empty accumulator.
    pub fn new() -> Self {
        Self::default()
    }

    /// Fold in one row of the system.
    pub fn push(&mut self, row: &nalgebra::SMatrix<f64, 1, N>) {
        let mut v = *row;
        for k in 0..N {
            let b = v[k];
            if b == 0.0 {
                continue;
            }
            let a = self.r[(k, k)];
            // sqrt(a² + b²) is exact enough and much cheaper than hypot; fall back to hypot
            // only if the squares overflow.
            let h = match (a * a + b * b).sqrt() {
                h if h.is_finite() => h,
                _ => a.hypot(b),
            };
            let (c, s) = (a / h, b / h);
            for j in k..N {
                let (rk, vj) = (self.r[(k, j)], v[j]);
                self.r[(k, j)] = c * rk + s * vj;
                v[j] = c * vj - s * rk;
            }
        }
    }

    /// The triangular factor `R`.
    pub fn factor(&self) -> &nalgebra::SMatrix<f64, N, N> {
        &self.r
    }
}

impl TriangularAccumulator<4> {
    /// The least-squares null vector of the accumulated system (unit norm) and its singular
    /// values in decreasing order, from the SVD of `R`.
    pub fn null_vector(&self) -> Result<(nalgebra::Vector4<f64>, [f64; 4])> {
        if !self.r.iter().all(|v| v.is_finite()) {
            return Err(MvgError::degenerate(
                "non-finite linear system",
                "check the input for NaN or infinite values",
            ));
        }
        let svd = self.r.svd(false, true);
        let vt = svd
            .v_t
            .ok_or_else(|| MvgError::degenerate("SVD failed", "check the input"))?;
        let mut order = [0usize, 1, 2, 3];
        order.sort_by(|&i, &j| svd.singular_values[j].total_cmp(&svd.singular_values[i]));
        let sv = order.map(|i| svd.singular_values[i]);
        Ok((vt.row(order[3]).transpose(), sv))
    }
}

/// Largest angle error (radians) that [`homogeneous_null_vector9`] accepts from its
/// normal-matrix tier. The bound is a posteriori: `‖M v − θ v‖ / (λ_8 − θ)` for the
/// inverse-iteration vector (with `λ_8` bounded below by a Cholesky test), `ε λ_1 / (λ_8 − λ_9)`
/// for the eigen-solver's. Either way the normal-matrix answer is used only when it is this
/// accurate; otherwise the Givens-QR tier, accurate to about `ε σ_1 / σ_8`, decides.
pub const NULL_VECTOR_ANGLE_TOL: f64 = 1e-11;

/// The unit least-squares null vector of a homogeneous system `A v = 0` with `N = 9` unknowns
/// (the entries of a 3×3 matrix: F, H, E),
/// or `None` when its null space is numerically more than one-dimensional
/// (`σ_{N−1} ≤ rank_tol · σ_1`), it carries no information, or a value is not finite.
///
/// `rows` visits the rows of `A`: it is called with a sink and must pass every row to it,
/// once per call. It is called once in the common case and a second time in the fallback.
///
/// Numerics, in two tiers:
/// 1. the normal matrix `M = AᵀA` is accumulated (`N(N+1)/2` products per row) and its
///    smallest eigenvector taken by Cholesky inverse iteration (a symmetric eigen-solve when
///    that converges slowly). Forming `M` squares the condition number, so the answer is
///    used only when its error bound is below [`NULL_VECTOR_ANGLE_TOL`] — the rule for
///    standardized data, where this tier is several times faster than QR;
/// 2. otherwise the rows are folded again into a triangular factor by Givens rotations
///    ([`TriangularAccumulator`], QR without `AᵀA`) and only that `N × N` factor goes
///    through an SVD, which resolves singular values down to `ε σ_1` and makes the rank test.
///
/// Both tiers give the same vector up to sign and rounding; the sign is whatever the solver
/// gives.
pub fn homogeneous_null_vector9(
    rows: impl Fn(&mut dyn FnMut(&[f64; 9])),
    rank_tol: f64,
) -> Option<nalgebra::SVector<f64, 9>> {
    let mut upper = [[0.0f64; 9]; 9];
    rows(&mut |r: &[f64; 9]| {
        for i in 0..9 {
            let ri = r[i];
            for j in i..9 {
                upper[i][j] += ri * r[j];
            }
        }
    });
    let normal = nalgebra::SMatrix::<f64, 9, 9>::from_fn(|i, j| upper[i.min(j)][i.max(j)]);
    homogeneous_null_vector9_with_normal(&normal, rows, rank_tol)
}

/// [`homogeneous_null_vector9`] when the caller has already formed the normal matrix
/// `normal = AᵀA` of the rows (for instance from low-order moments of structured rows, which
/// is cheaper than summing outer products); `rows` is only visited if the QR tier is needed.
pub fn homogeneous_null_vector9_with_normal(
    normal: &nalgebra::SMatrix<f64, 9, 9>,
    rows: impl Fn(&mut dyn FnMut(&[f64; 9])),
    rank_tol: f64,
) -> Option<nalgebra::SVector<f64, 9>> {
    const N: usize = 9;
    if !normal.iter().all(|v| v.is_finite()) {
        return None;
    }
    if let Some(v) = certified_smallest_eigenvector(normal) {
        return Some(v);
    }
    let mut acc = TriangularAccumulator::<N>::new();
    rows(&mut |r: &[f64; N]| acc.push(&nalgebra::SMatrix::<f64, 1, N>::from_row_slice(r)));
    let svd = acc.factor().svd(false, true);
    let vt = svd.v_t?;
    let s = svd.singular_values;
    let mut order: [usize; N] = std::array::from_fn(|i| i);
    order.sort_by(|&a, &b| s[b].total_cmp(&s[a]));
    if s[order[0]] <= 0.0 || s[order[N - 2]] <= rank_tol * s[order[0]] {
        return None;
    }
    Some(vt.row(order[N - 1]).transpose())
}

/// The median of some values (mean of the two middle ones for an even count; 0 for none).
pub(crate) fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let k = v.len() / 2;
    if v.len() % 2 == 1 {
        v[k]
    } else {
        0.5 * (v[k - 1] + v[k])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn qr_reduction_keeps_singular_values_and_null_vector() {
        for rows in [3usize, 4, 10, 200] {
            let a = DMatrix::from_fn(rows, 4, |i, j| {
                ((i * 7 + j * 3) % 11) as f64 - 5.0 + (i as f64).sin()
            });
            let (v, sv) = null_vector(&a).unwrap();
            let mut direct: Vec<f64> = a
                .clone()
                .resize_vertically(rows.max(4), 0.0)
                .singular_values()
                .iter()
                .copied()
                .collect();
            direct.sort_by(|x, y| y.total_cmp(x));
            for (x, y) in sv.iter().zip(&direct) {
                assert!(
                    (x - y).abs() <= 1e-10 * direct[0],
                    "rows {rows}: {sv:?} vs {direct:?}"
                );
            }
            assert!(((&a * &v).norm() - sv[3]).abs() <= 1e-10 * direct[0]);
            assert!((v.norm() - 1.0).abs() < 1e-12);
            // The streaming factor gives the same singular values and null vector.
            let mut acc = TriangularAccumulator::<4>::new();
            for i in 0..rows {
                acc.push(&a.fixed_view::<1, 4>(i, 0).into_owned());
            }
            let (w, sw) = acc.null_vector().unwrap();
            for (x, y) in sw.iter().zip(&direct) {
                assert!((x - y).abs() <= 1e-10 * direct[0], "streaming, rows {rows}");
            }
            if sv[3] < 0.5 * sv[2] {
                let d = (w - nalgebra::Vector4::from_column_slice(v.as_slice()))
                    .norm()
                    .min((w + nalgebra::Vector4::from_column_slice(v.as_slice())).norm());
                assert!(d < 1e-8, "rows {rows}: null vectors differ by {d}");
            }
        }
    }

    /// Rows orthogonal to a known unit vector `v`, with columns scaled by `scale`: the exact
    /// null vector of the scaled system is `v ./ scale` (normalized).
    fn system_with_null_vector(
        rows: usize,
        rank: usize,
        scale: &[f64; 9],
    ) -> (Vec<[f64; 9]>, nalgebra::SVector<f64, 9>) {
        let v =
            nalgebra::SVector::<f64, 9>::from_fn(|i, _| (i as f64 * 0.7).cos() + 0.3).normalize();
        // An orthonormal basis of v⊥: columns 1..9 of the Householder reflection taking e₀
        // to v; the system uses `rank` of them, and every row mixes those.
        let mut h = v;
        h[0] -= 1.0;
        let h = h.normalize();
        let reflect = nalgebra::SMatrix::<f64, 9, 9>::identity() - h * h.transpose() * 2.0;
        let basis: Vec<nalgebra::SVector<f64, 9>> =
            (1..=rank).map(|k| reflect.column(k).into_owned()).collect();
        // Mixing coefficients from a fixed linear congruential sequence, uniform in [−1, 1).
        let mut state: u64 = 0x2545_f491_4f6c_dd1d;
        let mut coefficient = move || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        };
        let a: Vec<[f64; 9]> = (0..rows)
            .map(|_| {
                let mut row = nalgebra::SVector::<f64, 9>::zeros();
                for b in &basis {
                    row += b * coefficient();
                }
                std::array::from_fn(|i| row[i] / scale[i])
            })
            .collect();
        let w = nalgebra::SVector::<f64, 9>::from_fn(|i, _| v[i] * scale[i]).normalize();
        (a, w)
    }

    fn solve(a: &[[f64; 9]]) -> Option<nalgebra::SVector<f64, 9>> {
        homogeneous_null_vector9(
            |sink| {
                for r in a {
                    sink(r);
                }
            },
            1e-10,
        )
    }

    #[test]
    fn homogeneous_null_vector_is_accurate_in_both_tiers() {
        // Unit column scales: the normal-matrix tier; pixel-like scales (columns differing
        // by 10⁶, as x_j ⊗ x_i in raw pixels): the normal matrix is too ill-conditioned to
        // trust and the QR tier answers.
        let pixel = [1e-6, 1e-6, 1e-3, 1e-6, 1e-6, 1e-3, 1e-3, 1e-3, 1.0];
        for (scale, tol) in [([1.0; 9], 1e-12), (pixel, 1e-9)] {
            let (a, w) = system_with_null_vector(100, 8, &scale);
            let v = solve(&a).expect("unique null vector");
            let d = (v - w).norm().min((v + w).norm());
            assert!(d < tol, "scale {scale:?}: error {d:e}");
        }
    }

    #[test]
    fn homogeneous_null_vector_rejects_a_two_dimensional_null_space() {
        let (a, _) = system_with_null_vector(100, 7, &[1.0; 9]);
        assert!(solve(&a).is_none());
        let (a, _) = system_with_null_vector(5, 8, &[1.0; 9]);
        assert!(solve(&a).is_none(), "5 rows cannot fix 8 directions");
        let mut bad = system_with_null_vector(20, 8, &[1.0; 9]).0;
        bad[3][4] = f64::NAN;
        assert!(solve(&bad).is_none());
    }
}
