//! Least-squares similarity alignment (Umeyama 1991, with scale).

use crate::error::{MvgError, Result};
use crate::geom::{Mat3, Mat4};
use nalgebra::Vector3;

/// A similarity `x ↦ s R x + t` (`s > 0`, `det R = +1`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Similarity {
    /// Scale `s > 0`.
    pub s: f64,
    /// Rotation, `det R = +1`.
    pub r: Mat3,
    /// Translation.
    pub t: Vector3<f64>,
}

impl Similarity {
    /// The identity.
    pub fn identity() -> Self {
        Self {
            s: 1.0,
            r: Mat3::identity(),
            t: Vector3::zeros(),
        }
    }

    /// `s R x + t`.
    pub fn apply(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.r * x * self.s + self.t
    }

    /// The 4×4 matrix `[[s R, t], [0, 1]]` acting on homogeneous points.
    pub fn to_matrix(&self) -> Mat4 {
        let mut m = Mat4::identity();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&(self.r * self.s));
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.t);
        m
    }

    /// `Σ ‖s R src_k + t − dst_k‖²`.
    pub fn cost(&self, src: &[Vector3<f64>], dst: &[Vector3<f64>]) -> f64 {
        src.iter()
            .zip(dst)
            .map(|(a, b)| (self.apply(a) - b).norm_squared())
            .sum()
    }
}

/// The similarity minimizing `Σ ‖s R src_k + t − dst_k‖²` with `det R = +1` (Umeyama).
///
/// With means `μ_s, μ_d`, source variance `σ_s² = (1/n) Σ ‖src_k − μ_s‖²`, cross-covariance
/// `Σ = (1/n) Σ (dst_k − μ_d)(src_k − μ_s)ᵀ = U D Vᵀ` and `S = diag(1, 1, sign(det U det V))`:
/// `R = U S Vᵀ`, `s = tr(D S) / σ_s²`, `t = μ_d − s R μ_s`.
///
/// Errors with [`MvgError::InvalidInput`] when the lengths differ or a coordinate is not
/// finite, and with [`MvgError::Degenerate`] for fewer than 3 points or when either set is
/// collinear (rank of `Σ` below 2: the rotation is not determined).
pub fn align_similarity(src: &[Vector3<f64>], dst: &[Vector3<f64>]) -> Result<Similarity> {
    super::check_matched(src, dst)?;
    let degenerate = || {
        MvgError::degenerate(
            "similarity alignment needs at least 3 non-collinear points in both sets",
            "use more points, spread off a line",
        )
    };
    let n = src.len();
    if n < 3 {
        return Err(degenerate());
    }
    let nf = n as f64;
    let ms = src.iter().sum::<Vector3<f64>>() / nf;
    let md = dst.iter().sum::<Vector3<f64>>() / nf;
    let mut cov = Mat3::zeros();
    let mut var_s = 0.0;
    let mut src_cov = Mat3::zeros();
    for (a, b) in src.iter().zip(dst) {
        let (a, b) = (a - ms, b - md);
        cov += b * a.transpose();
        src_cov += a * a.transpose();
        var_s += a.norm_squared();
    }
    cov /= nf;
    src_cov /= nf;
    var_s /= nf;
    let src_sv = src_cov.svd(false, false).singular_values;
    if var_s <= 0.0 || src_sv[1] <= 1e-12 * src_sv[0] {
        return Err(degenerate());
    }
    let svd = cov.svd(true, true);
    let (u, vt, d) = (
        svd.u.ok_or_else(degenerate)?,
        svd.v_t.ok_or_else(degenerate)?,
        svd.singular_values,
    );
    if d[1] <= 1e-12 * d[0] {
        return Err(degenerate());
    }
    let mut sgn = Vector3::new(1.0, 1.0, 1.0);
    if u.determinant() * vt.determinant() < 0.0 {
        sgn.z = -1.0;
    }
    let r = u * Mat3::from_diagonal(&sgn) * vt;
    let s = d.dot(&sgn) / var_s;
    let t = md - r * ms * s;
    Ok(Similarity { s, r, t })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Unit};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_similarity(rng: &mut ChaCha8Rng) -> Similarity {
        let axis = Unit::new_normalize(Vector3::new(
            rng.random::<f64>() - 0.5,
            rng.random::<f64>() - 0.5,
            rng.random::<f64>() - 0.5,
        ));
        let r = Rotation3::from_axis_angle(&axis, rng.random_range(-3.0..3.0)).into_inner();
        let t = Vector3::new(
            rng.random_range(-10.0..10.0),
            rng.random_range(-10.0..10.0),
            rng.random_range(-10.0..10.0),
        );
        Similarity {
            s: rng.random_range(0.1..10.0),
            r,
            t,
        }
    }

    fn cloud(rng: &mut ChaCha8Rng, n: usize) -> Vec<Vector3<f64>> {
        (0..n)
            .map(|_| {
                Vector3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                )
            })
            .collect()
    }

    #[test]
    fn recovers_an_exact_similarity() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for n in [3, 4, 20] {
            for _ in 0..20 {
                let g = random_similarity(&mut rng);
                let src = cloud(&mut rng, n);
                let dst: Vec<_> = src.iter().map(|p| g.apply(p)).collect();
                let h = align_similarity(&src, &dst).unwrap();
                assert!((h.s - g.s).abs() < 1e-9 * g.s, "{} vs {}", h.s, g.s);
                assert!((h.r - g.r).norm() < 1e-9);
                assert!((h.t - g.t).norm() < 1e-9 * (1.0 + g.t.norm()));
                assert!((h.r.determinant() - 1.0).abs() < 1e-12);
                assert!(h.to_matrix().fixed_view::<3, 1>(0, 3) == h.t);
            }
        }
    }

    #[test]
    fn is_the_least_squares_optimum_under_noise() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let g = random_similarity(&mut rng);
        let src = cloud(&mut rng, 30);
        let dst: Vec<_> = src
            .iter()
            .map(|p| g.apply(p) + cloud(&mut rng, 1)[0] * 0.05 * g.s)
            .collect();
        let h = align_similarity(&src, &dst).unwrap();
        let c0 = h.cost(&src, &dst);
        let eps = 1e-4;
        for k in 0..7 {
            for sign in [-1.0, 1.0] {
                let mut p = h;
                match k {
                    0 => p.s *= 1.0 + sign * eps,
                    1..=3 => {
                        let mut w = Vector3::zeros();
                        w[k - 1] = sign * eps;
                        p.r = Rotation3::new(w).into_inner() * p.r;
                    }
                    _ => p.t[k - 4] += sign * eps * g.s,
                }
                assert!(
                    p.cost(&src, &dst) > c0,
                    "perturbation {k} {sign} lowers the cost"
                );
            }
        }
    }

    #[test]
    fn mirrored_data_still_gives_a_rotation() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let src = cloud(&mut rng, 10);
        let dst: Vec<_> = src.iter().map(|p| Vector3::new(-p.x, p.y, p.z)).collect();
        let h = align_similarity(&src, &dst).unwrap();
        assert!((h.r.determinant() - 1.0).abs() < 1e-12 && h.s > 0.0);
    }

    #[test]
    fn degenerate_sets() {
        let line: Vec<_> = (0..5)
            .map(|k| Vector3::new(k as f64, 2.0 * k as f64, 0.0))
            .collect();
        assert!(align_similarity(&line, &line).unwrap_err().is_degenerate());
        let two = [Vector3::zeros(), Vector3::x()];
        assert!(align_similarity(&two, &two).unwrap_err().is_degenerate());
        assert!(!align_similarity(&two, &two[..1])
            .unwrap_err()
            .is_degenerate());
        // Coplanar (non-collinear) points are fine.
        let plane: Vec<_> = (0..6)
            .map(|k| Vector3::new((k % 3) as f64, (k / 3) as f64, 0.0))
            .collect();
        assert!(align_similarity(&plane, &plane).is_ok());
    }
}
