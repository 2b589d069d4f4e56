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
        }
    }
}
