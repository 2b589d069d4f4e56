//! The parametrization of F shared by the optimal estimators: the 9 entries (row-major) as a
//! redundant tangent space, with the scale gauge and the consistency constraint `det F = 0`.
//!
//! Steps satisfy the linearized constraint `tr(cof(F)ᵀ δF) = −det F` and are orthogonal to F
//! itself (the scale gauge), so 7 directions remain — the degrees of freedom of the epipolar
//! geometry. The retraction projects `F + δF` back onto rank 2 (SVD) and unit norm, so every
//! state is exactly consistent.

use super::eight_point::enforce_rank2;
use crate::estimate::residuals::cofactor;
use crate::geom::Mat3;
use nalgebra::DMatrix;

/// Row-major 9-vector of a 3×3 matrix.
pub(crate) fn vec9(m: &Mat3) -> [f64; 9] {
    let mut v = [0.0; 9];
    v.copy_from_slice(m.transpose().as_slice());
    v
}

/// `(det F, d det/dδ)` as a 1 × 9 constraint.
pub(crate) fn det_constraint(f: &Mat3) -> (Vec<f64>, DMatrix<f64>) {
    // The gradient of det F with respect to the entries is the cofactor matrix.
    let cof = cofactor(f);
    (
        vec![f.determinant()],
        DMatrix::from_row_slice(1, 9, &vec9(&cof)),
    )
}

/// The scale gauge: the direction of F itself.
pub(crate) fn scale_gauge(f: &Mat3) -> DMatrix<f64> {
    DMatrix::from_column_slice(9, 1, &vec9(f))
}

/// `F + δF` projected to rank 2 and unit Frobenius norm.
pub(crate) fn retract(f: &Mat3, delta: &[f64]) -> Mat3 {
    enforce_rank2(&(f + Mat3::from_row_slice(delta)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cofactor_is_the_determinant_gradient() {
        let f = Mat3::new(0.3, -1.2, 0.5, 2.0, 0.1, -0.7, 0.4, 0.9, 1.5);
        let cof = cofactor(&f);
        for a in 0..3 {
            for b in 0..3 {
                let mut g = f;
                g[(a, b)] += 1e-7;
                let fd = (g.determinant() - f.determinant()) / 1e-7;
                assert!((fd - cof[(a, b)]).abs() < 1e-6);
            }
        }
    }
}
