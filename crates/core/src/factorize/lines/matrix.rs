//! The via-point matrix: balancing, orthonormalization of each line's pair of columns, joining
//! with the point block, and reading 3D lines back from the factorization.
//!
//! The transferred via-points of `L` lines form a `3m × 2L` matrix `W_L = P (Y_1 Z_1 … Y_L
//! Z_L)` of rank 4, like the rescaled point matrix `W_P = P (X_1 … X_n)`. Any column operation
//! within one line's pair, `(y z) → (y z) A` with `A` a nonsingular 2×2 matrix, only picks two
//! other points of the same 3D line, so it is free; a row-triplet rescaling must be common to
//! all columns. Hence:
//!
//! - [`balance_line_block`]: Sturm–Triggs balancing with the two columns of a line as one
//!   group ([`balance_measurement`] with `column_group = 2`), then
//!   [`orthonormalize_line_pairs`] so that the two via-points of each line are well separated
//!   (Triggs, CVPR'96, §3).
//! - [`join_points_and_lines`]: `[W_P | W_L]` balanced *jointly* (the row-triplet factors must
//!   be shared by the two blocks, so balancing them separately would break rank 4), then the
//!   line pairs orthonormalized.
//! - [`lines_from_structure`]: after `rank4_factorize`, the 4-vectors of each line's two
//!   columns of `X` are two points spanning the reconstructed 3D line.

use super::super::balance::{balance_measurement, BalanceOptions, BalanceReport};
use crate::error::{MvgError, Result};
use crate::geom::{Mat34, Vec3, Vec4};
use faer::MatRef;
use nalgebra::DMatrix;

/// Sine of the angle between a line's two via-point columns (as `3m`-vectors) below which
/// they count as parallel: the line's via-points coincide in every view.
pub const PAIR_SINE_LIMIT: f64 = 1e-12;

/// Orthonormalize the two columns of every line in `w`, whose lines occupy the columns
/// `first..`, two per line, symmetrically: `A → A (AᵀA)^{-1/2} · ‖A‖_F / √2` for each
/// `3m × 2` pair `A`.
///
/// The Löwdin (symmetric) orthonormalization treats both via-points alike (Gram–Schmidt would
/// keep the first one's direction), and the final factor keeps the pair's Frobenius norm, so
/// a balanced pair stays balanced as a group; afterwards the two columns are orthogonal and of
/// equal norm `‖A‖_F / √2`. It is computed stably as `A (AᵀA)^{-1/2} = Q U` from the thin QR
/// factorization `A = Q R` (Gram–Schmidt with one reorthogonalization) and the rotation
/// `U = (R + det(R) R⁻ᵀ) / ‖·‖` (the orthogonal polar factor of the 2×2 `R`, in closed form),
/// so the result is orthonormal to rounding however close the two via-points are.
///
/// Precondition: an even number of columns from `first` on. Errors: a pair whose columns are
/// zero or parallel to within [`PAIR_SINE_LIMIT`] (degenerate).
pub fn orthonormalize_line_pairs(w: &mut DMatrix<f64>, first: usize) -> Result<()> {
    for l in 0..(w.ncols() - first) / 2 {
        let c = first + 2 * l;
        let (a, b) = (w.column(c).clone_owned(), w.column(c + 1).clone_owned());
        let (na, nb) = (a.norm(), b.norm());
        let degenerate = || {
            MvgError::degenerate(
                format!("the two via-point columns of line {l} are parallel or zero"),
                "choose two distinct via-points on the line, or drop it",
            )
        };
        if !(na > 0.0 && nb > 0.0 && na.is_finite() && nb.is_finite()) {
            return Err(degenerate());
        }
        let q1 = &a / na;
        let mut r12 = q1.dot(&b);
        let mut b2 = &b - &q1 * r12;
        let again = q1.dot(&b2);
        b2 -= &q1 * again;
        r12 += again;
        let r22 = b2.norm();
        if r22 <= PAIR_SINE_LIMIT * nb {
            return Err(degenerate());
        }
        let q2 = b2 / r22;
        // R = [[na, r12], [0, r22]]; R + det(R) R⁻ᵀ = [[na + r22, r12], [−r12, na + r22]].
        let (cs, sn) = (na + r22, r12);
        let h = cs.hypot(sn);
        let (cs, sn) = (cs / h, sn / h);
        let scale = (na * na + nb * nb).sqrt() / std::f64::consts::SQRT_2;
        // Q U with U = [[cs, sn], [−sn, cs]].
        w.column_mut(c).copy_from(&((&q1 * cs - &q2 * sn) * scale));
        w.column_mut(c + 1)
            .copy_from(&((&q1 * sn + &q2 * cs) * scale));
    }
    Ok(())
}

/// Balance a line via-point matrix `W_L` (`3m × 2L`) in place for a lines-only factorization:
/// [`balance_measurement`] with `column_group = 2` (each line's pair to unit Frobenius norm,
/// each row triplet to `L / m`, repeated to `opts.tolerance`), then
/// [`orthonormalize_line_pairs`] (which keeps each pair's norm; the row triplets then stay
/// balanced only approximately, as the orthonormalization mixes the two columns).
///
/// Errors: those of the two steps.
pub fn balance_line_block(w: &mut DMatrix<f64>, opts: &BalanceOptions) -> Result<BalanceReport> {
    let report = balance_measurement(w, 2, opts)?;
    orthonormalize_line_pairs(w, 0)?;
    Ok(report)
}

/// A joint measurement matrix `[W_P | W_L]` ready for `rank4_factorize`.
#[derive(Debug, Clone, PartialEq)]
pub struct JointMeasurement {
    /// `3m × (n + 2L)`: the `n` point columns first, then two columns per line.
    pub w: DMatrix<f64>,
    /// Number of point columns `n`.
    pub points: usize,
    /// Number of lines `L`.
    pub lines: usize,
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
/// factor is within `opts.tolerance` of 1 (this is [`balance_measurement`] with
/// `column_group = 2` on the matrix in which every point column is paired with a zero
/// column). Then every line pair is orthonormalized ([`orthonormalize_line_pairs`]). With
/// `None` only the orthonormalization is done (for ablations).
///
/// Preconditions: the same `3m` rows (`m ≥ 2`) in both blocks, an even number of line columns;
/// either block may have no columns (but not both). Errors: those of the balancing and the
/// orthonormalization (a zero point column or row triplet, a degenerate line pair).
pub fn join_points_and_lines(
    points: &DMatrix<f64>,
    lines: &DMatrix<f64>,
    balance: Option<&BalanceOptions>,
) -> Result<JointMeasurement> {
    let n = points.ncols();
    let k = lines.ncols();
    let rows = if n > 0 { points.nrows() } else { lines.nrows() };
    let mut w = DMatrix::<f64>::zeros(rows, n + k);
    if n > 0 {
        w.columns_mut(0, n).copy_from(points);
    }
    if k > 0 {
        w.columns_mut(n, k).copy_from(lines);
    }
    let report = match balance {
        None => BalanceReport::none(),
        Some(opts) => {
            // Pair each point column with a zero column so that points and lines are groups of
            // two columns; zero columns change neither the group nor the row norms.
            let mut padded = DMatrix::<f64>::zeros(rows, 2 * n + k);
            for p in 0..n {
                padded.column_mut(2 * p).copy_from(&w.column(p));
            }
            if k > 0 {
                padded.columns_mut(2 * n, k).copy_from(lines);
            }
            let report = balance_measurement(&mut padded, 2, opts)?;
            for p in 0..n {
                w.column_mut(p).copy_from(&padded.column(2 * p));
            }
            if k > 0 {
                w.columns_mut(n, k).copy_from(&padded.columns(2 * n, k));
            }
            report
        }
    };
    orthonormalize_line_pairs(&mut w, n)?;
    Ok(JointMeasurement {
        w,
        points: n,
        lines: k / 2,
        balance: report,
    })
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
    use super::super::test_scene::random_scene;
    use super::*;
    use crate::factorize::rank4::{rank4_factorize, Rank4Method};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn orthonormalization_keeps_each_line_and_separates_its_points() {
        let s = random_scene(4, 5, 2);
        let mut w = DMatrix::<f64>::zeros(12, 10);
        for (i, p) in s.cameras.iter().enumerate() {
            for l in 0..5 {
                // Nearly coincident via-points, badly scaled.
                let y = p * s.via[l][0] * 3.0;
                let z = p * (s.via[l][0] * 0.999 + s.via[l][1] * 0.001) * 0.2;
                w.fixed_view_mut::<3, 1>(3 * i, 2 * l).copy_from(&y);
                w.fixed_view_mut::<3, 1>(3 * i, 2 * l + 1).copy_from(&z);
            }
        }
        let before = w.clone();
        orthonormalize_line_pairs(&mut w, 0).unwrap();
        for l in 0..5 {
            let (a, b) = (w.column(2 * l), w.column(2 * l + 1));
            let norm2 = before.columns(2 * l, 2).norm_squared();
            assert!(a.dot(&b).abs() < 1e-12 * norm2);
            assert!((a.norm_squared() - norm2 / 2.0).abs() < 1e-12 * norm2);
            assert!((b.norm_squared() - norm2 / 2.0).abs() < 1e-12 * norm2);
            // Still images of points of the same line in every view.
            for i in 0..4 {
                for c in 0..2 {
                    let y: Vec3 = w.fixed_view::<3, 1>(3 * i, 2 * l + c).into();
                    assert!(s.lines[i][l].dot(&y).abs() < 1e-10 * y.norm() * s.lines[i][l].norm());
                }
            }
        }
        // Symmetric: swapping the two columns swaps the results.
        let mut swapped = before.clone();
        swapped.swap_columns(0, 1);
        orthonormalize_line_pairs(&mut swapped, 0).unwrap();
        assert!((swapped.column(0) - w.column(1)).norm() < 1e-12 * w.column(1).norm());
        let mut bad = before.clone();
        let c0 = bad.column(0).clone_owned();
        bad.column_mut(1).copy_from(&(c0 * 2.0));
        let e = orthonormalize_line_pairs(&mut bad, 0).unwrap_err();
        assert!(e.to_string().contains("line 0 are parallel"), "{e}");
    }

    /// Exact point and line blocks of one scene, with per-view factors `f_i` common to both
    /// and arbitrary column scales.
    fn blocks(
        seed: u64,
        m: usize,
        n: usize,
        l: usize,
    ) -> (Vec<Mat34>, DMatrix<f64>, DMatrix<f64>, Vec<Vec<Vec3>>) {
        let s = random_scene(m, l, seed);
        let mut rng = ChaCha8Rng::seed_from_u64(seed + 100);
        let f: Vec<f64> = (0..m)
            .map(|_| 10f64.powf(rng.random_range(-2.0..2.0)))
            .collect();
        let pts: Vec<Vec4> = (0..n)
            .map(|_| Vec4::from_fn(|_, _| rng.random_range(-1.0..1.0)))
            .collect();
        let wp = DMatrix::from_fn(3 * m, n, |r, c| {
            f[r / 3] * (s.cameras[r / 3] * pts[c])[r % 3]
        });
        let wl = DMatrix::from_fn(3 * m, 2 * l, |r, c| {
            f[r / 3] * (s.cameras[r / 3] * s.via[c / 2][c % 2])[r % 3] * (1.0 + c as f64)
        });
        (s.cameras, wp, wl, s.lines)
    }

    #[test]
    fn joined_blocks_have_rank_4_and_factorize_onto_the_lines() {
        let (m, n, l) = (5, 9, 7);
        let (_, wp, wl, lines) = blocks(4, m, n, l);
        let opts = BalanceOptions::default();
        let j = join_points_and_lines(&wp, &wl, Some(&opts)).unwrap();
        assert!(j.balance.converged);
        assert_eq!((j.points, j.lines), (n, l));
        let f = rank4_factorize(crate::linalg::to_faer(&j.w).as_ref(), Rank4Method::Svd).unwrap();
        assert!(f.relative_residual() < 1e-12, "{}", f.relative_residual());
        let cams = cameras_from_stack(f.p.as_ref());
        let rec = lines_from_structure(f.x.as_ref(), n, l);
        for (i, p) in cams.iter().enumerate() {
            for (k, line) in rec.iter().enumerate() {
                let got = project_line(p, line);
                let want = lines[i][k];
                assert!(
                    got.cross(&want).norm() < 1e-9 * got.norm() * want.norm(),
                    "view {i} line {k}"
                );
            }
        }
        // Balancing: every point column and line pair of unit norm up to the final
        // orthonormalization (which keeps the pair norms exactly).
        for p in 0..n {
            assert!((j.w.column(p).norm_squared() - 1.0).abs() < 1e-5);
        }
        for k in 0..l {
            assert!((j.w.columns(n + 2 * k, 2).norm_squared() - 1.0).abs() < 1e-5);
        }
        // Lines only, and points only.
        let mut wl_bal = wl.clone();
        balance_line_block(&mut wl_bal, &opts).unwrap();
        assert!(
            rank4_factorize(crate::linalg::to_faer(&wl_bal).as_ref(), Rank4Method::Svd)
                .unwrap()
                .relative_residual()
                < 1e-12
        );
        let none = DMatrix::<f64>::zeros(3 * m, 0);
        let jl = join_points_and_lines(&none, &wl, Some(&opts)).unwrap();
        assert!((jl.w.clone() - wl_bal).norm() < 1e-9 * jl.w.norm());
        let jp = join_points_and_lines(&wp, &none, None).unwrap();
        assert_eq!(jp.w, wp);
        assert_eq!(jp.balance, BalanceReport::none());
    }

    #[test]
    fn separately_balanced_blocks_would_not_have_rank_4() {
        // Why the join balances jointly: separate row-triplet factors break the rank.
        let (_, mut wp, mut wl, _) = blocks(6, 5, 9, 7);
        balance_measurement(&mut wp, 1, &BalanceOptions::default()).unwrap();
        balance_measurement(&mut wl, 2, &BalanceOptions::default()).unwrap();
        let j = join_points_and_lines(&wp, &wl, None).unwrap();
        let f = rank4_factorize(crate::linalg::to_faer(&j.w).as_ref(), Rank4Method::Svd).unwrap();
        assert!(f.relative_residual() > 1e-6, "{}", f.relative_residual());
    }

    #[test]
    fn a_zero_point_column_cannot_be_balanced() {
        let (_, wp, wl, _) = blocks(1, 3, 5, 3);
        let mut zero = wp.clone();
        zero.column_mut(2).fill(0.0);
        let e = join_points_and_lines(&zero, &wl, Some(&BalanceOptions::default()));
        assert!(e.is_err());
    }
}
