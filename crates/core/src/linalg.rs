//! The one place where nalgebra and faer meet, and the null-space solves built on them.
//!
//! Small fixed-size objects live in nalgebra; systems whose size grows with the data are
//! solved with faer's thin SVD.

use crate::error::{MvgError, Result};
use nalgebra::{DMatrix, DVector};

/// Copy a nalgebra matrix into a faer matrix.
pub fn to_faer(a: &DMatrix<f64>) -> faer::Mat<f64> {
    faer::Mat::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)])
}

/// Copy a faer matrix into a nalgebra matrix.
pub fn from_faer(a: faer::MatRef<'_, f64>) -> DMatrix<f64> {
    DMatrix::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)])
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
}
