//! The via-point matrix: balancing, orthonormalization of each line's pair of columns, joining
//! with the point block, and reading 3D lines back from the factorization.
//!
//! The transferred via-points of `L` lines form a `3m × 2L` matrix `W_L = P (Y_1 Z_1 … Y_L
//! Z_L)` of rank 4, like the rescaled point matrix `W_P = P (X_1 … X_n)`. Any column operation
//! within one line's pair, `(y z) → (y z) A` with `A` a nonsingular 2×2 matrix, only picks two
//! other points of the same 3D line, so it is free; a row-triplet rescaling must be common to
//! all columns. Hence:
//!
//! - [`join_points_and_lines`]: `[W_P | W_L]` balanced *jointly* (the row-triplet factors must
//!   be shared by the two blocks, so balancing them separately would break rank 4), then the
//!   line pairs orthonormalized ([`orthonormalize_line_pairs`]) so that the two via-points of
//!   each line are well separated (Triggs, CVPR'96, §3). With no point columns this is the
//!   balancing of a lines-only factorization.
//! - [`lines_from_structure`]: after `rank4_factorize`, the 4-vectors of each line's two
//!   columns of `X` are two points spanning the reconstructed 3D line.
//!
//! The matrices whose size grows with the data are faer matrices; the 3-vectors of one view
//! are read and written with [`via_point`] and [`set_via_point`].

use super::super::balance::{balance_scales, BalanceOptions, BalanceReport};
use crate::error::{MvgError, Result};
use crate::geom::{Mat34, Vec3, Vec4};
use crate::linalg::{product, thin_svd};
use faer::{Mat, MatMut, MatRef};

/// Sine of the angle between a line's two via-point columns (as `3m`-vectors) below which
/// they count as parallel: the line's via-points coincide in every view.
pub const PAIR_SINE_LIMIT: f64 = 1e-12;

/// Rows `3 view .. 3 view + 3` of column `col` of a stacked `3m × k` matrix.
pub fn via_point(w: MatRef<'_, f64>, view: usize, col: usize) -> Vec3 {
    Vec3::from_fn(|r, _| w[(3 * view + r, col)])
}

/// Write `y` into rows `3 view .. 3 view + 3` of column `col` of a stacked `3m × k` matrix.
pub fn set_via_point(mut w: MatMut<'_, f64>, view: usize, col: usize, y: &Vec3) {
    for (r, v) in y.iter().enumerate() {
        w[(3 * view + r, col)] = *v;
    }
}

/// Orthonormalize the two columns of every line in `w`, whose lines occupy the columns
/// `first..`, two per line, symmetrically: `A → A (AᵀA)^{-1/2} · ‖A‖_F / √2` for each
/// `3m × 2` pair `A`.
///
/// The Löwdin (symmetric) orthonormalization treats both via-points alike (Gram–Schmidt would
/// keep the first one's direction), and the final factor keeps the pair's Frobenius norm, so
/// a balanced pair stays balanced as a group; afterwards the two columns are orthogonal and of
/// equal norm `‖A‖_F / √2`. It is computed from the thin SVD `A = U S Vᵀ` as the orthogonal
/// polar factor `A (AᵀA)^{-1/2} = U Vᵀ`, orthonormal to rounding however close the two
/// via-points are. The sine of the angle between the columns `a`, `b` is
/// `√det(AᵀA) / (‖a‖ ‖b‖) = s₁ s₂ / (‖a‖ ‖b‖)`.
///
/// Precondition: an even number of columns from `first` on. Errors: a pair whose columns are
/// zero, not finite or parallel to within [`PAIR_SINE_LIMIT`] (degenerate).
pub fn orthonormalize_line_pairs(mut w: MatMut<'_, f64>, first: usize) -> Result<()> {
    for l in 0..(w.ncols() - first) / 2 {
        let pair = w.as_ref().subcols(first + 2 * l, 2);
        let (na, nb) = (pair.col(0).norm_l2(), pair.col(1).norm_l2());
        let degenerate = || {
            MvgError::degenerate(
                format!("the two via-point columns of line {l} are parallel or zero"),
                "choose two distinct via-points on the line, or drop it",
            )
        };
        if !(na > 0.0 && nb > 0.0 && na.is_finite() && nb.is_finite()) {
            return Err(degenerate());
        }
        let (u, s, v) = thin_svd(pair)?;
        if s[0] * s[1] <= PAIR_SINE_LIMIT * na * nb {
            return Err(degenerate());
        }
        let scale = s[0].hypot(s[1]) / std::f64::consts::SQRT_2;
        let polar = product(u.as_ref(), v.transpose());
        w.as_mut()
            .subcols_mut(first + 2 * l, 2)
            .copy_from(faer::Scale(scale) * &polar);
    }
    Ok(())
}

/// A joint measurement matrix `[W_P | W_L]` ready for `rank4_factorize`.
#[derive(Debug, Clone, PartialEq)]
pub struct JointMeasurement {
    /// `3m × (n + 2L)`: the `n` point columns first, then two columns per line.
    pub w: Mat<f64>,
    /// What the joint balancing did ([`BalanceReport::none`] without balancing).
    pub balance: BalanceReport,
}

/// Join a point block `W_P` (`3m × n`, columns `λ_ip x_ip`) and a line block `W_L`
/// (`3m × 2L`, [`LineTransfer::via_points`](super::LineTransfer::via_points) or a selection)
/// into one matrix for `rank4_factorize`.
///
/// The two blocks must carry the same per-view scale factors: build them from the same links
/// with the same `F`, `e` (or tensor) scales and pass them unbalanced (column rescalings are
/// harmless, row-triplet rescalings must be common). With `balance = Some(opts)` the joint
/// matrix is balanced with points and lines weighted alike: each point column and each line
/// pair to unit squared norm and each row triplet to `(n + L) / m`, alternately until every
/// factor is within `opts.tolerance` of 1 ([`balance_scales`] on the `m × (n + L)` squared
/// norms of the row triplets of each point and each line pair; the Sturm–Triggs balancing
/// with a line's two columns as one group). Then every line pair is orthonormalized
/// ([`orthonormalize_line_pairs`], which keeps each pair's norm; the row triplets then stay
/// balanced only approximately, as it mixes the two columns). With `None` only the
/// orthonormalization is done (for ablations).
///
/// Preconditions: the same `3m` rows (`m ≥ 2`) in both blocks, an even number of line columns;
/// either block may have no columns (but not both; a point block without columns may have no
/// rows). Errors: those of the balancing and the orthonormalization (a zero point column or
/// row triplet, a non-finite entry, a degenerate line pair).
pub fn join_points_and_lines(
    points: MatRef<'_, f64>,
    lines: MatRef<'_, f64>,
    balance: Option<&BalanceOptions>,
) -> Result<JointMeasurement> {
    let (n, k) = (points.ncols(), lines.ncols());
    let rows = if n > 0 { points.nrows() } else { lines.nrows() };
    let mut w = Mat::<f64>::zeros(rows, n + k);
    if n > 0 {
        w.as_mut().subcols_mut(0, n).copy_from(points);
    }
    if k > 0 {
        w.as_mut().subcols_mut(n, k).copy_from(lines);
    }
    let report = match balance {
        None => BalanceReport::none(),
        Some(opts) => {
            // Column group of each column: the point itself, or the line of a pair.
            let group = |c: usize| if c < n { c } else { n + (c - n) / 2 };
            let (m, groups) = (rows / 3, n + k / 2);
            let mut norms = Mat::<f64>::zeros(m, groups);
            for c in 0..n + k {
                for r in 0..rows {
                    norms[(r / 3, group(c))] += w[(r, c)].powi(2);
                }
            }
            let target = groups as f64 / m as f64;
            let s = balance_scales(norms.as_ref(), target, 1.0, opts, "measurement matrix")?;
            for c in 0..n + k {
                for r in 0..rows {
                    w[(r, c)] *= s.rows[r / 3] * s.cols[group(c)];
                }
            }
            s.report
        }
    };
    orthonormalize_line_pairs(w.as_mut(), n)?;
    Ok(JointMeasurement { w, balance: report })
}

/// The reconstructed 3D lines: line `l` is spanned by columns `first + 2l` and `first + 2l + 1`
/// of the structure matrix `x` (`4 × (first + 2L)` or wider, `Rank4::x`), returned as that
/// pair of homogeneous 4-vectors (two points of the line; any two independent combinations of
/// them describe the same line).
pub fn lines_from_structure(x: MatRef<'_, f64>, first: usize, lines: usize) -> Vec<[Vec4; 2]> {
    let col = |c: usize| Vec4::from_fn(|r, _| x[(r, c)]);
    (0..lines)
        .map(|l| [col(first + 2 * l), col(first + 2 * l + 1)])
        .collect()
}

/// The stacked cameras `P` (`3m × 4`, `Rank4::p`) as `m` 3×4 matrices.
pub fn cameras_from_stack(p: MatRef<'_, f64>) -> Vec<Mat34> {
    (0..p.nrows() / 3)
        .map(|i| Mat34::from_fn(|r, c| p[(3 * i + r, c)]))
        .collect()
}

/// The image of a 3D line spanned by two points `Y`, `Z` in camera `P`: the homogeneous line
/// `(P Y) × (P Z)` (zero when the line passes through the camera centre).
pub fn project_line(p: &Mat34, line: &[Vec4; 2]) -> Vec3 {
    (p * line[0]).cross(&(p * line[1]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::factorize::balance::balance_measurement;
    use crate::factorize::rank4::{rank4_factorize, Rank4Method};
    use crate::synth::{projective_lines, ProjectiveLines};
    use crate::testing::{assert_count_failing, assert_per_trial};

    /// Seeds of every sweep.
    const TRIALS: u64 = 50;

    // Noise-free sweeps: every bound is a rounding bound (no ML floor applies).

    #[test]
    fn orthonormalization_keeps_each_line_and_separates_its_points() {
        // Per trial (4 views, 5 lines with nearly coincident, badly scaled via-points): the
        // worst departure from orthogonal columns of equal norm ‖A‖_F / √2 (relative to
        // ‖A‖_F²), from the measured lines, and from symmetry (swapping the two columns swaps
        // the results); two parallel columns must be refused.
        let (mut orthonormal, mut on_lines, mut symmetric) = (vec![], vec![], vec![]);
        let mut refused = vec![];
        for seed in 0..TRIALS {
            let s = projective_lines(4, 5, 0, seed);
            let mut w = Mat::<f64>::zeros(12, 10);
            for (i, p) in s.cameras.iter().enumerate() {
                for l in 0..5 {
                    let y = p * s.via[l][0] * 3.0;
                    let z = p * (s.via[l][0] * 0.999 + s.via[l][1] * 0.001) * 0.2;
                    set_via_point(w.as_mut(), i, 2 * l, &y);
                    set_via_point(w.as_mut(), i, 2 * l + 1, &z);
                }
            }
            let before = w.clone();
            orthonormalize_line_pairs(w.as_mut(), 0).unwrap();
            let (mut orth, mut off) = (0.0f64, 0.0f64);
            for l in 0..5 {
                let (a, b) = (w.col(2 * l), w.col(2 * l + 1));
                let norm2 = before.subcols(2 * l, 2).squared_norm_l2();
                orth = orth
                    .max((a.transpose() * b).abs() / norm2)
                    .max((a.squared_norm_l2() - norm2 / 2.0).abs() / norm2)
                    .max((b.squared_norm_l2() - norm2 / 2.0).abs() / norm2);
                for i in 0..4 {
                    for c in 0..2 {
                        let y = via_point(w.as_ref(), i, 2 * l + c);
                        let li = s.lines[i][l];
                        off = off.max(li.dot(&y).abs() / (y.norm() * li.norm()));
                    }
                }
            }
            orthonormal.push(orth);
            on_lines.push(off);
            let mut swapped = before.clone();
            let c0 = swapped.col(0).to_owned();
            let c1 = swapped.col(1).to_owned();
            swapped.col_mut(0).copy_from(&c1);
            swapped.col_mut(1).copy_from(&c0);
            orthonormalize_line_pairs(swapped.as_mut(), 0).unwrap();
            symmetric.push((swapped.col(0) - w.col(1)).norm_l2() / w.col(1).norm_l2());
            let mut bad = before.clone();
            bad.col_mut(1).copy_from(faer::Scale(2.0) * before.col(0));
            refused.push(
                orthonormalize_line_pairs(bad.as_mut(), 0)
                    .is_err_and(|e| e.to_string().contains("line 0 are parallel")),
            );
        }
        // Measured maxima over the 50 trials: 9.3e-16, 6.6e-12 and 1.2e-11 (the rounding of the
        // asymmetry is divided by the pairs' small sines); none above the bounds, one allowed for
        // margin; every parallel pair refused.
        assert_per_trial(&orthonormal, 1e-12, 1, "departure from orthonormal pairs");
        assert_per_trial(
            &on_lines,
            1e-10,
            1,
            "worst via-point distance from its line",
        );
        assert_per_trial(&symmetric, 1e-10, 1, "asymmetry of the orthonormalization");
        assert_count_failing(&refused, 0, "parallel columns refused");
    }

    /// Exact point and line blocks of a scene of `m` views, `n` points and `l` lines, with
    /// the scene's per-view factors common to both and column scales `1 + c`.
    fn blocks(s: &ProjectiveLines) -> (Mat<f64>, Mat<f64>) {
        let (m, n, l) = (s.cameras.len(), s.points.len(), s.via.len());
        let f = &s.view_scales;
        let wp = Mat::from_fn(3 * m, n, |r, c| {
            f[r / 3] * (s.cameras[r / 3] * s.points[c])[r % 3]
        });
        let wl = Mat::from_fn(3 * m, 2 * l, |r, c| {
            f[r / 3] * (s.cameras[r / 3] * s.via[c / 2][c % 2])[r % 3] * (1.0 + c as f64)
        });
        (wp, wl)
    }

    #[test]
    fn joined_blocks_have_rank_4_and_factorize_onto_the_lines() {
        // Per trial (5 views, 9 points, 7 lines): the relative residual of the rank-4
        // factorization of the balanced joint matrix and of the lines alone, the worst sine
        // between a reprojected and a true image line, and the worst departure of a point
        // column's or a line pair's squared norm from 1 (the balancing's target, which the
        // final orthonormalization keeps for the pairs).
        let (mut residual, mut lines_only, mut reprojected, mut balanced) =
            (vec![], vec![], vec![], vec![]);
        let mut converged = vec![];
        let opts = BalanceOptions::default();
        for seed in 0..TRIALS {
            let s = projective_lines(5, 7, 9, seed);
            let (n, l) = (9, 7);
            let (wp, wl) = blocks(&s);
            let j = join_points_and_lines(wp.as_ref(), wl.as_ref(), Some(&opts)).unwrap();
            converged.push(j.balance.converged);
            let f = rank4_factorize(j.w.as_ref(), Rank4Method::Svd).unwrap();
            residual.push(f.relative_residual());
            let cams = cameras_from_stack(f.p.as_ref());
            let rec = lines_from_structure(f.x.as_ref(), n, l);
            let mut worst = 0.0f64;
            for (i, p) in cams.iter().enumerate() {
                for (k, line) in rec.iter().enumerate() {
                    let (got, want) = (project_line(p, line), s.lines[i][k]);
                    worst = worst.max(got.cross(&want).norm() / (got.norm() * want.norm()));
                }
            }
            reprojected.push(worst);
            let pairs = (0..n)
                .map(|p| j.w.col(p).squared_norm_l2())
                .chain((0..l).map(|k| j.w.subcols(n + 2 * k, 2).squared_norm_l2()));
            balanced.push(pairs.map(|v| (v - 1.0).abs()).fold(0.0, f64::max));
            let none = Mat::<f64>::zeros(0, 0);
            let jl = join_points_and_lines(none.as_ref(), wl.as_ref(), Some(&opts)).unwrap();
            let fl = rank4_factorize(jl.w.as_ref(), Rank4Method::Svd).unwrap();
            lines_only.push(fl.relative_residual());
            // Points only, unbalanced: nothing changes.
            let jp = join_points_and_lines(wp.as_ref(), none.as_ref(), None).unwrap();
            assert!(jp.w == wp && jp.balance == BalanceReport::none());
        }
        // Measured maxima over the 50 trials: 1.8e-15, 1.8e-15, 6.7e-14 and 3.2e-7 (the
        // balancing stops at its tolerance); none above the bounds, one allowed for margin; the
        // balancing converged on every trial.
        assert_count_failing(&converged, 0, "joint balancing converged");
        assert_per_trial(&residual, 1e-12, 1, "joint rank-4 relative residual");
        assert_per_trial(&lines_only, 1e-12, 1, "lines-only rank-4 relative residual");
        assert_per_trial(&reprojected, 1e-9, 1, "worst sine to the true image line");
        assert_per_trial(&balanced, 1e-5, 1, "worst squared norm departure from 1");
    }

    #[test]
    fn separately_balanced_blocks_would_not_have_rank_4() {
        // Why the join balances jointly: separate row-triplet factors break the rank. Per
        // trial (5 views, 9 points, 7 lines), the relative residual must stay above 1e-6.
        let mut residual = vec![];
        for seed in 0..TRIALS {
            let (wp, wl) = blocks(&projective_lines(5, 7, 9, seed));
            let (mut wp, mut wl) = (wp, wl);
            balance_measurement(wp.as_mut(), 1, &BalanceOptions::default()).unwrap();
            balance_measurement(wl.as_mut(), 2, &BalanceOptions::default()).unwrap();
            let j = join_points_and_lines(wp.as_ref(), wl.as_ref(), None).unwrap();
            let f = rank4_factorize(j.w.as_ref(), Rank4Method::Svd).unwrap();
            residual.push(f.relative_residual() > 1e-6);
        }
        // Measured: the smallest residual of the 50 trials is 1.3e-2; one trial may fail.
        assert_count_failing(&residual, 1, "relative residual above 1e-6");
    }

    #[test]
    fn a_zero_point_column_cannot_be_balanced() {
        let mut refused = vec![];
        for seed in 0..TRIALS {
            let (mut wp, wl) = blocks(&projective_lines(3, 3, 5, seed));
            wp.col_mut(2).fill(0.0);
            let opts = BalanceOptions::default();
            refused.push(join_points_and_lines(wp.as_ref(), wl.as_ref(), Some(&opts)).is_err());
        }
        assert_count_failing(&refused, 0, "zero point column refused");
    }
}
