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
/// Uses nalgebra for small systems and faer's thin SVD for large ones (more than 64 rows).
/// Errors with [`MvgError::Degenerate`] if the SVD fails (non-finite input).
pub fn null_vector(a: &DMatrix<f64>) -> Result<(DVector<f64>, Vec<f64>)> {
    let (rows, cols) = a.shape();
    if rows == 0 || cols == 0 || !a.iter().all(|v| v.is_finite()) {
        return Err(MvgError::degenerate(
            "empty or non-finite linear system",
            "check the input for NaN or infinite values",
        ));
    }
    if rows <= 64 {
        // Pad to square so that the full right singular basis exists when rows < cols.
        let padded;
        let a = if rows < cols {
            padded = a.clone().resize_vertically(cols, 0.0);
            &padded
        } else {
            a
        };
        let svd = a.clone().svd(false, true);
        let vt = svd
            .v_t
            .ok_or_else(|| MvgError::degenerate("SVD failed", "check the input"))?;
        let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
        order.sort_by(|&i, &j| svd.singular_values[j].total_cmp(&svd.singular_values[i]));
        let sv: Vec<f64> = order.iter().map(|&i| svd.singular_values[i]).collect();
        let last = *order.last().expect("non-empty");
        Ok((vt.row(last).transpose(), sv))
    } else {
        let fa = to_faer(a);
        let svd = fa
            .thin_svd()
            .map_err(|_| MvgError::degenerate("SVD did not converge", "check the input"))?;
        let s = svd.S().column_vector();
        let k = s.nrows();
        let sv: Vec<f64> = (0..k).map(|i| s[i]).collect();
        let v = svd.V();
        if k < cols {
            // Thin SVD of a wide matrix: cannot happen here (rows > 64 ≥ cols in practice).
            return Err(MvgError::degenerate(
                "system has more unknowns than equations",
                "add equations",
            ));
        }
        Ok((DVector::from_fn(cols, |i, _| v[(i, k - 1)]), sv))
    }
}
