//! Iterative refinement of line via-points (Triggs, CVPR'96, §4.1 "Iterative Factorization"): "the
//! reprojected via-point is perturbed orthogonally to lie on the measured image line".
//!
//! After a factorization `W ≈ P X`, the reprojection `ŷ_i = P_i Y` of a via-point is close to,
//! but not on, the measured image line `l_i`. The corrected via-point replaces it in the next
//! via-point matrix, keeping the depth information of `ŷ_i` and the measurement `l_i`:
//!
//! ```text
//!   Homogeneous:  y' = ŷ − ((l · ŷ) / ‖l‖²) l              (default)
//!   ImagePlane:   y' = ŷ − ((l · ŷ) / (l₁² + l₂²)) (l₁, l₂, 0)
//! ```
//!
//! Both satisfy `l · y' = 0` exactly. [`LineCorrection::Homogeneous`] is the orthogonal
//! projection of the 3-vector `ŷ` onto the plane `l · y = 0` of `ℝ³`: the nearest point of the
//! line in the very norm the factorization minimizes (`‖W − P X‖_F` over the entries of the
//! standardized homogeneous vectors), so alternating it with the rank-4 factorization is an
//! alternating least-squares descent on that norm (up to the rebalancing). In standardized
//! coordinates (`|x|, |y| ≲ 1`) it also moves the image point nearly perpendicularly to the
//! line. [`LineCorrection::ImagePlane`] moves the image point `ŷ / ŷ₃` exactly along the image
//! normal of the line, to the foot of the perpendicular, and keeps the third coordinate (the
//! projective depth) unchanged; it needs a line that is not the line at infinity.

use super::matrix::{set_via_point, via_point};
use crate::geom::Vec3;
use crate::linalg::product;
use faer::{Mat, MatRef};

/// How a reprojected via-point is moved onto its measured image line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LineCorrection {
    /// `y' = ŷ − ((l·ŷ)/‖l‖²) l`: orthogonal projection in homogeneous coordinates.
    #[default]
    Homogeneous,
    /// `y' = ŷ − ((l·ŷ)/(l₁²+l₂²)) (l₁, l₂, 0)`: the foot of the perpendicular in the image,
    /// same projective depth.
    ImagePlane,
}

/// Move `y` onto the line `l` (`l · y' = 0`) as `how` says (module documentation). For
/// [`LineCorrection::ImagePlane`] and the line at infinity (`l₁ = l₂ = 0`), `y` is returned
/// unchanged.
pub fn correct_onto_line(y: &Vec3, l: &Vec3, how: LineCorrection) -> Vec3 {
    // The direction of the move: `l`, or its image normal `(l₁, l₂, 0)`.
    let along = match how {
        LineCorrection::Homogeneous => *l,
        LineCorrection::ImagePlane => Vec3::new(l.x, l.y, 0.0),
    };
    let n = along.norm_squared();
    if n > 0.0 {
        y - along * (l.dot(y) / n)
    } else {
        *y
    }
}

/// The corrected via-point matrix for the next factorization: for every view `i` and line
/// `l`, the reprojections `P_i Y_l`, `P_i Z_l` moved onto the measured line `lines[i][l]`
/// ([`correct_onto_line`]).
///
/// `p`: stacked cameras (`3m × 4`, `Rank4::p`); `via`: the via-points (`4 × 2L`, the line
/// columns of `Rank4::x`, two per line); `lines[i][l]`: the measured standardized image lines,
/// as given to the transfer. Returns `3m × 2L`, to be balanced and orthonormalized again
/// (with the points' block when factorizing jointly) before refactorizing.
///
/// Preconditions: `m ≥ 1` views of the same `L` lines, `p` of shape `3m × 4` and `via` of
/// shape `4 × 2L`.
pub fn corrected_via_points(
    p: MatRef<'_, f64>,
    via: MatRef<'_, f64>,
    lines: &[Vec<Vec3>],
    how: LineCorrection,
) -> Mat<f64> {
    let (m, n) = (lines.len(), lines[0].len());
    let reproj = product(p, via);
    let mut out = Mat::<f64>::zeros(3 * m, 2 * n);
    for (i, view) in lines.iter().enumerate() {
        for c in 0..2 * n {
            let y = correct_onto_line(&via_point(reproj.as_ref(), i, c), &view[c / 2], how);
            set_via_point(out.as_mut(), i, c, &y);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corrections_put_the_point_on_the_line() {
        let l = Vec3::new(0.3, -0.8, 0.2);
        let y = Vec3::new(0.5, 0.1, 0.9);
        let h = correct_onto_line(&y, &l, LineCorrection::Homogeneous);
        assert!(l.dot(&h).abs() < 1e-15);
        // Orthogonal in ℝ³: the move is along l.
        assert!((h - y).cross(&l).norm() < 1e-15);
        let g = correct_onto_line(&y, &l, LineCorrection::ImagePlane);
        assert!(l.dot(&g).abs() < 1e-15);
        assert_eq!(g.z, y.z);
        // The foot of the perpendicular in the image: the image move is along (l1, l2).
        let (a, b) = (y.xy() / y.z, g.xy() / g.z);
        let d = b - a;
        assert!((d.x * l.y - d.y * l.x).abs() < 1e-15);
        // Points already on the line do not move; the line is scale-free.
        assert!(
            (correct_onto_line(&h, &(l * -3.0), LineCorrection::Homogeneous) - h).norm() < 1e-15
        );
        let inf = Vec3::new(0.0, 0.0, 1.0);
        assert_eq!(correct_onto_line(&y, &inf, LineCorrection::ImagePlane), y);
    }

    #[test]
    fn corrected_matrix_shapes() {
        let p = faer::Mat::from_fn(6, 4, |r, c| (r * 4 + c) as f64 + 1.0);
        let via = faer::Mat::from_fn(4, 2, |r, c| (r + c) as f64 * 0.1 + 1.0);
        let lines = vec![
            vec![Vec3::new(1.0, 2.0, 3.0)],
            vec![Vec3::new(-1.0, 0.5, 2.0)],
        ];
        let w = corrected_via_points(
            p.as_ref(),
            via.as_ref(),
            &lines,
            LineCorrection::Homogeneous,
        );
        for (i, view) in lines.iter().enumerate() {
            for c in 0..2 {
                let y = via_point(w.as_ref(), i, c);
                assert!(view[0].dot(&y).abs() < 1e-12 * y.norm());
            }
        }
    }
}
