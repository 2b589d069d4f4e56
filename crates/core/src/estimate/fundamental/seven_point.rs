//! The minimal 7-point solver for the fundamental matrix.
//!
//! Seven correspondences give seven linear equations `(x_j ⊗ x_i) · vec_r(F) = 0`; in general
//! their null space is a pencil `μ F_1 + λ F_2`, and the rank-2 members are the real roots of
//! the homogeneous cubic `det(μ F_1 + λ F_2) = 0` — one or three fundamental matrices.
//!
//! Numerics (all on the stack, fixed-size):
//! - the pencil is the last two columns of `Q` in a Householder QR, with column pivoting, of
//!   the transposed 9×7 design (backward stable, and the pivots reveal a rank < 7);
//! - the cubic is never solved in a parametrization where its leading coefficient can vanish:
//!   the pencil basis is first rotated so that the member at `t = ∞` has the largest
//!   `|det|` among six sampled directions, which puts every real root, including what would be
//!   a "root at infinity" of `det(F_1 + λ F_2)`, at a finite, bounded `t`;
//! - the real roots of the monic cubic are bracketed between its critical points and the
//!   Cauchy bound and found by safeguarded Newton iteration, with tangent (double) roots kept.

use super::eight_point::{
    check_correspondences, epipolar_row, normalize_fundamental, standardize_pairs, RANK_TOL,
};
use crate::error::{MvgError, Result};
use crate::estimate::residuals::cofactor;
use crate::geom::{Mat3, Vec2};
use nalgebra::SMatrix;

/// The pencil of the seven epipolar equations: an orthonormal basis (as 9-vectors, reshaped
/// row-major) of the null space of the 7×9 design, or `None` when that null space has
/// dimension > 2 (a pivot of the column-pivoted QR `≤ RANK_TOL ×` the first) or a value is not
/// finite.
fn pencil_basis(xi: &[Vec2], xj: &[Vec2]) -> Option<(Mat3, Mat3)> {
    // Column k of Aᵀ is the design row of pair k: the QR of Aᵀ gives null(A) as the trailing
    // columns of the full Q, i.e. the trailing rows of Qᵀ.
    let rows: [[f64; 9]; 7] = std::array::from_fn(|k| epipolar_row(&xi[k], &xj[k]));
    let at = SMatrix::<f64, 9, 7>::from_fn(|r, k| rows[k][r]);
    if !at.iter().all(|v| v.is_finite()) {
        return None;
    }
    let qr = at.col_piv_qr();
    let pivots = qr.r().diagonal();
    if pivots.iter().any(|p| p.abs() <= RANK_TOL * pivots[0].abs()) {
        return None;
    }
    let mut qt = SMatrix::<f64, 9, 9>::identity();
    qr.q_tr_mul(&mut qt);
    let null_column = |r: usize| Mat3::from_fn(|a, b| qt[(r, 3 * a + b)]);
    Some((null_column(7), null_column(8)))
}

/// Coefficients `[c_0, c_1, c_2, c_3]` of `det(A + t B) = c_0 + c_1 t + c_2 t² + c_3 t³`
/// (for 3×3 matrices: `c_1 = cof(A) : B`, `c_2 = cof(B) : A`, `:` the entrywise inner product).
fn det_pencil(a: &Mat3, b: &Mat3) -> [f64; 4] {
    [
        a.determinant(),
        cofactor(a).dot(b),
        cofactor(b).dot(a),
        b.determinant(),
    ]
}

/// A monic cubic `t³ + a t² + b t + c`.
#[derive(Clone, Copy)]
struct MonicCubic {
    a: f64,
    b: f64,
    c: f64,
}

impl MonicCubic {
    #[inline]
    fn value(&self, t: f64) -> f64 {
        ((t + self.a) * t + self.b) * t + self.c
    }

    #[inline]
    fn value_and_slope(&self, t: f64) -> (f64, f64) {
        (self.value(t), (3.0 * t + 2.0 * self.a) * t + self.b)
    }

    /// Magnitude of the terms at `t`: the scale of the rounding error of [`Self::value`].
    #[inline]
    fn term_scale(&self, t: f64) -> f64 {
        let u = t.abs();
        ((u + self.a.abs()) * u + self.b.abs()) * u + self.c.abs()
    }

    /// The root in `[lo, hi]`, where the values at the ends have opposite signs: Newton steps
    /// that stay inside the (shrinking) bracket, bisection otherwise.
    fn root_in(&self, mut lo: f64, mut hi: f64) -> f64 {
        let lo_negative = self.value(lo) < 0.0;
        let mut t = 0.5 * (lo + hi);
        for _ in 0..100 {
            let (f, df) = self.value_and_slope(t);
            if f == 0.0 {
                return t;
            }
            if (f < 0.0) == lo_negative {
                lo = t;
            } else {
                hi = t;
            }
            let step = f / df;
            let tol = 4.0 * f64::EPSILON * t.abs().max(1.0);
            if step.abs() <= tol {
                return t - step;
            }
            if hi - lo <= tol {
                return 0.5 * (lo + hi);
            }
            let next = t - step;
            t = if next > lo && next < hi {
                next
            } else {
                0.5 * (lo + hi)
            };
        }
        t
    }

    /// Every real root (1 to 3 of them, increasing), a tangent root counted once.
    fn real_roots(&self) -> ([f64; 3], usize) {
        let mut roots = [0.0; 3];
        let mut k = 0;
        // Cauchy: all roots lie strictly inside ±bound, so value(−bound) < 0 < value(bound).
        let bound = 1.0 + self.a.abs().max(self.b.abs()).max(self.c.abs());
        let disc = self.a * self.a - 3.0 * self.b;
        if disc <= 0.0 {
            roots[0] = self.root_in(-bound, bound);
            return (roots, 1);
        }
        // Critical points of 3t² + 2at + b, computed without cancellation (product b/3).
        let sq = disc.sqrt();
        let (t_max, t_min) = if self.a >= 0.0 {
            let t_max = -(self.a + sq) / 3.0;
            (t_max, self.b / (3.0 * t_max))
        } else {
            let t_min = (sq - self.a) / 3.0;
            (self.b / (3.0 * t_min), t_min)
        };
        let tangent = |t: f64| self.value(t).abs() <= 16.0 * f64::EPSILON * self.term_scale(t);
        let (p_max, p_min) = (self.value(t_max), self.value(t_min));
        let mut push = |r: f64| {
            roots[k] = r;
            k += 1;
        };
        if tangent(t_max) {
            push(t_max);
        } else if p_max > 0.0 {
            push(self.root_in(-bound, t_max));
            if p_min < 0.0 && !tangent(t_min) {
                push(self.root_in(t_max, t_min));
            }
        }
        if tangent(t_min) {
            push(t_min);
        } else if p_min < 0.0 {
            push(self.root_in(t_min, bound));
        }
        (roots, k)
    }
}

/// `(sin θ, cos θ)` for `θ = kπ/6`, `k = 0..6`: the sampled directions of the pencil.
const DIRECTIONS: [(f64, f64); 6] = [
    (0.0, 1.0),
    (0.5, 0.866_025_403_784_438_6),
    (0.866_025_403_784_438_6, 0.5),
    (1.0, 0.0),
    (0.866_025_403_784_438_6, -0.5),
    (0.5, -0.866_025_403_784_438_6),
];

/// The rank-2 members of the pencil spanned by the orthonormal (as 9-vectors) `f1`, `f2`,
/// normalized by [`normalize_fundamental`] and pushed into `out`; returns how many.
///
/// Zero when every member is numerically singular (`|det| ≤ 1e-14` over the sampled unit
/// members), in which case the pencil does not single out any fundamental matrix.
fn rank2_members(f1: &Mat3, f2: &Mat3, out: &mut Vec<Mat3>) -> usize {
    // det(cos θ f1 + sin θ f2) is a trigonometric polynomial of degree 3; 6 samples on [0, π)
    // (12 on the circle, more than twice the degree) bound its maximum, so the best sample
    // is within a constant factor of the largest |det| of any unit member.
    let c = det_pencil(f1, f2);
    let det_at =
        |s: f64, co: f64| ((c[3] * s + c[2] * co) * s + c[1] * co * co) * s + c[0] * co * co * co;
    let (mut best, mut d_best) = (0, 0.0f64);
    for (k, &(s, co)) in DIRECTIONS.iter().enumerate() {
        let d = det_at(s, co);
        if d.abs() > d_best.abs() {
            (best, d_best) = (k, d);
        }
    }
    if d_best.abs() <= 1e-14 {
        return 0;
    }
    // Members G_0 + t G_∞ for t ∈ ℝ, with det G_∞ the best sample: the cubic's leading
    // coefficient is bounded away from 0 relative to the others, so all roots are finite.
    let (s, co) = DIRECTIONS[best];
    let g_inf = f1 * co + f2 * s;
    let g0 = f2 * co - f1 * s;
    let p = det_pencil(&g0, &g_inf);
    let cubic = MonicCubic {
        a: p[2] / p[3],
        b: p[1] / p[3],
        c: p[0] / p[3],
    };
    let (roots, k) = cubic.real_roots();
    for &t in &roots[..k] {
        out.push(normalize_fundamental(&(g0 + g_inf * t)));
    }
    k
}

/// The 7-point solver in the coordinates given (the caller standardizes): every real
/// fundamental matrix consistent with exactly 7 correspondences, `x_jᵀ F x_i = 0`.
///
/// The null space of the 7×9 design is the pencil `F_1 + λ F_2`; every real root of the cubic
/// `det(F_1 + λ F_2) = 0` is returned, and so is the root at infinity (`F_2` itself when
/// `det F_2 = 0`) — internally the pencil is reparametrized so that no root is at infinity.
/// Each solution is normalized by [`normalize_fundamental`] (unit Frobenius norm, largest
/// entry positive); the solutions satisfy the seven equations and `det F = 0` to rounding.
///
/// `out` is cleared first and receives the 1 or 3 solutions; the return value is their
/// number. It is 0 when the sample is degenerate — the null space has dimension > 2 (last
/// pivot of the QR of the design `≤ 1e-10 ×` the first, for example when the 7 points lie on
/// one world plane or a correspondence is repeated) or every member of the pencil is singular
/// — and when the input does not have exactly 7 finite pairs. No allocation besides `out`.
pub fn fundamental_7point_raw(xi: &[Vec2], xj: &[Vec2], out: &mut Vec<Mat3>) -> usize {
    out.clear();
    if xi.len() != 7 || xj.len() != 7 {
        return 0;
    }
    match pencil_basis(xi, xj) {
        Some((f1, f2)) => rank2_members(&f1, &f2, out),
        None => 0,
    }
}

/// The 7-point algorithm on pixel correspondences: every real fundamental matrix (1 or 3)
/// through exactly 7 pairs, `x_jᵀ F x_i = 0`, each with unit Frobenius norm and the
/// largest-magnitude entry positive.
///
/// Both images are Hartley-standardized (`x' = T x`), [`fundamental_7point_raw`] runs there and
/// each solution is returned to pixels as `F = T_jᵀ F' T_i`, so the solution set is equivariant
/// under similarities of either image.
///
/// Errors:
/// - [`MvgError::InvalidInput`]: lengths differ, not exactly 7 pairs, non-finite coordinates;
/// - [`MvgError::Degenerate`]: all points of one image coincide, or the 7 correspondences do
///   not determine a pencil of fundamental matrices (their epipolar equations have rank < 7:
///   points on one world plane, repeated correspondences).
pub fn fundamental_7point(xi: &[Vec2], xj: &[Vec2]) -> Result<Vec<Mat3>> {
    check_correspondences(xi, xj, 7, true, "the 7-point algorithm")?;
    let (ti, tj, si, sj) = standardize_pairs(xi, xj)?;
    let mut out = Vec::with_capacity(3);
    if fundamental_7point_raw(&si, &sj, &mut out) == 0 {
        return Err(MvgError::degenerate(
            "the 7 correspondences do not determine a pencil of fundamental matrices (their \
             epipolar equations have rank < 7, e.g. the points lie on one world plane or a \
             pair is repeated)",
            "choose 7 correspondences of points in general position, not all on one plane",
        ));
    }
    Ok(out
        .iter()
        .map(|f| normalize_fundamental(&(tj.t.transpose() * f * ti.t)))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::{hom, projective_distance};
    use crate::synth::{self, Noise, Protocol, SynthOptions};

    fn two_views(seed: u64, n: usize) -> (Vec<Vec2>, Vec<Vec2>, Mat3) {
        super::super::eight_point::tests::two_views(seed, n, 0.0)
    }

    fn dist(a: &Mat3, b: &Mat3) -> f64 {
        projective_distance(a.as_slice(), b.as_slice())
    }

    fn closest(fs: &[Mat3], f: &Mat3) -> f64 {
        fs.iter().map(|g| dist(g, f)).fold(f64::INFINITY, f64::min)
    }

    /// `|x_jᵀ F x_i| / (‖x_j‖ ‖F‖ ‖x_i‖)`, a scale-free epipolar residual.
    fn relative_residual(f: &Mat3, a: &Vec2, b: &Vec2) -> f64 {
        hom(b).dot(&(f * hom(a))).abs() / (hom(a).norm() * f.norm() * hom(b).norm())
    }

    #[test]
    fn noise_free_one_root_is_the_truth_and_all_roots_are_valid() {
        let mut three = 0;
        for seed in 0..50 {
            let (xi, xj, truth) = two_views(seed, 7);
            let fs = fundamental_7point(&xi, &xj).unwrap();
            assert!(
                fs.len() == 1 || fs.len() == 3,
                "seed {seed}: {} roots",
                fs.len()
            );
            three += usize::from(fs.len() == 3);
            assert!(
                closest(&fs, &truth) < 1e-9,
                "seed {seed}: {}",
                closest(&fs, &truth)
            );
            for f in &fs {
                assert!((f.norm() - 1.0).abs() < 1e-14);
                assert!(
                    f.determinant().abs() < 1e-12,
                    "seed {seed}: det {}",
                    f.determinant()
                );
                for (a, b) in xi.iter().zip(&xj) {
                    assert!(relative_residual(f, a, b) < 1e-12, "seed {seed}");
                }
            }
        }
        // Both cases occur on these scenes, so both branches of the cubic are exercised.
        assert!(
            three > 0 && three < 50,
            "{three} of 50 samples had three roots"
        );
    }

    #[test]
    fn roots_are_equivariant_under_pixel_similarities() {
        for seed in 0..10 {
            let (xi, xj, _) = two_views(100 + seed, 7);
            let fs = fundamental_7point(&xi, &xj).unwrap();
            let (si, di, sj, dj) = (1000.0, Vec2::new(-4e5, 2e5), 0.02, Vec2::new(3.0, -7.0));
            let yi: Vec<Vec2> = xi.iter().map(|p| p * si + di).collect();
            let yj: Vec<Vec2> = xj.iter().map(|p| p * sj + dj).collect();
            let gs = fundamental_7point(&yi, &yj).unwrap();
            assert_eq!(fs.len(), gs.len(), "seed {seed}");
            let ai = Mat3::new(si, 0.0, di.x, 0.0, si, di.y, 0.0, 0.0, 1.0);
            let aj = Mat3::new(sj, 0.0, dj.x, 0.0, sj, dj.y, 0.0, 0.0, 1.0);
            let (ai_inv, aj_inv) = (ai.try_inverse().unwrap(), aj.try_inverse().unwrap());
            for f in &fs {
                let expected = aj_inv.transpose() * f * ai_inv;
                assert!(
                    closest(&gs, &expected) < 1e-8,
                    "seed {seed}: {}",
                    closest(&gs, &expected)
                );
            }
        }
    }

    #[test]
    fn root_at_infinity_is_found() {
        for seed in 0..50 {
            // Pencil basis (F_1, F_2) with F_2 the true rank-2 matrix: det(F_1 + λ F_2) has a
            // vanishing leading coefficient, and the solution F_2 sits at λ = ∞ (found to the
            // rounding of the cubic's coefficients, 1e-12 on most seeds).
            let (_, _, truth) = two_views(seed, 7);
            let other = Mat3::new(0.3, -1.0, 0.2, 0.5, 0.1, 0.9, -0.7, 0.4, 0.25);
            let f2 = truth / truth.norm();
            let f1 = other - f2 * other.dot(&f2);
            let f1 = f1 / f1.norm();
            let mut out = Vec::new();
            let k = rank2_members(&f1, &f2, &mut out);
            assert!(k >= 1);
            assert!(
                closest(&out, &f2) < 1e-10,
                "seed {seed}: {}",
                closest(&out, &f2)
            );
        }
    }

    #[test]
    fn cubic_roots_including_multiple_ones() {
        // (coefficients a, b, c; expected roots; tolerance). A root of multiplicity m is only
        // determined to about ε^(1/m) by the rounded coefficients.
        let cases: [([f64; 3], &[f64], f64); 5] = [
            // (t − 1)(t − 2)(t + 3) = t³ − 7t + 6
            ([0.0, -7.0, 6.0], &[-3.0, 1.0, 2.0], 1e-14),
            // (t − 1)²(t + 2) = t³ − 3t + 2: the double root is kept (once).
            ([0.0, -3.0, 2.0], &[-2.0, 1.0], 1e-7),
            // (t − 1)³
            ([-3.0, 3.0, -1.0], &[1.0], 2e-5),
            // t (t² + 1): one real root.
            ([0.0, 1.0, 0.0], &[0.0], 1e-14),
            // Widely spread roots: (t − 1e-3)(t − 5)(t + 40)
            ([34.999, -200.035, 0.2], &[-40.0, 1e-3, 5.0], 1e-12),
        ];
        for ([a, b, c], expected, tol) in cases {
            let (roots, k) = MonicCubic { a, b, c }.real_roots();
            assert_eq!(k, expected.len(), "{a} {b} {c}: {:?}", &roots[..k]);
            for (r, e) in roots[..k].iter().zip(expected) {
                assert!((r - e).abs() < tol * e.abs().max(1.0), "{r} vs {e}");
            }
        }
    }

    #[test]
    fn degenerate_samples_give_no_solution() {
        for seed in 0..50 {
            // Seven points of one world plane: rank 6.
            let opts = SynthOptions::seeded(seed)
                .with_views(2)
                .with_noise(Noise::None);
            let s = synth::generate(Protocol::Plane, &opts).unwrap();
            let xi: Vec<Vec2> = (0..7).map(|t| s.tracks.get(0, t).unwrap()).collect();
            let xj: Vec<Vec2> = (0..7).map(|t| s.tracks.get(1, t).unwrap()).collect();
            let mut out = vec![Mat3::identity()];
            assert_eq!(fundamental_7point_raw(&xi, &xj, &mut out), 0);
            assert!(out.is_empty());
            let e = fundamental_7point(&xi, &xj).unwrap_err();
            assert!(matches!(e, MvgError::Degenerate { .. }), "{e}");
            // A repeated correspondence.
            let (mut xi, mut xj, _) = two_views(seed, 7);
            xi[6] = xi[2];
            xj[6] = xj[2];
            assert!(matches!(
                fundamental_7point(&xi, &xj),
                Err(MvgError::Degenerate { .. })
            ));
        }
    }

    #[test]
    fn bad_input_is_invalid() {
        for seed in 0..50 {
            let (xi, xj, _) = two_views(seed, 8);
            let invalid = |r: Result<Vec<Mat3>>| matches!(r, Err(MvgError::InvalidInput { .. }));
            assert!(invalid(fundamental_7point(&xi, &xj)));
            assert!(invalid(fundamental_7point(&xi[..6], &xj[..6])));
            assert!(invalid(fundamental_7point(&xi[..7], &xj[..6])));
            let mut bad = xi[..7].to_vec();
            bad[3].x = f64::NAN;
            assert!(invalid(fundamental_7point(&bad, &xj[..7])));
            let mut out = Vec::new();
            assert_eq!(fundamental_7point_raw(&bad, &xj[..7], &mut out), 0);
            assert_eq!(fundamental_7point_raw(&xi, &xj, &mut out), 0);
        }
    }
}
