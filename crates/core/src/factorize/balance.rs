//! Balancing of the rescaled measurement matrix before its rank-4 factorization.
//!
//! Rescaling the column of a point (`X_p → ν_p X_p`) or the row triplet of an image
//! (`P_i → μ_i P_i`) leaves the projective reconstruction unchanged when `W` has rank 4, but
//! with noise the Frobenius-norm factorization weighs each entry by its size: depths whose
//! average scale drifts along a chain (the fundamental matrices and epipoles have arbitrary
//! scales) would let a few images or points dominate. Balancing rescales them to a common
//! order of magnitude. Two schemes, both iterated to a stated tolerance:
//!
//! - [`balance_measurement`] (Sturm & Triggs, ECCV'96, §3.2): on `W` itself,
//!   each column (or each group of columns, e.g. the two via-points of a line) to unit norm,
//!   then each row triplet to unit norm, repeated.
//! - [`balance_depths`] (Triggs, CVPR'96, §2.2, "Balancing"): on the `m × n` matrix of
//!   depths `λ_ip` (enough when the image points are standardized, so `‖x_ip‖ ≈ 1`): each row
//!   (image) to length `√n`, then each column (point) to length `√m`, repeated.
//!
//! A sweep multiplies every row (triplet) and every column (group) by a positive factor; the
//! iteration stops when every factor of a sweep is within `tolerance` of 1 (the relative
//! change of the matrix entries is then below about `2·tolerance`). This is Sinkhorn-style
//! alternating scaling of the squared entries, which converges linearly for a matrix without
//! zero rows or columns.

use crate::error::{MvgError, Result};
use faer::linalg::matmul::matmul;
use faer::{Accum, Col, MatMut, MatRef, Par};

/// Which balancing to apply before factorizing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Balancing {
    /// No rescaling (for ablations: the papers report up to 20 % larger 3D errors).
    None,
    /// Columns and row triplets of `W` ([`balance_measurement`]), the ECCV'96 scheme.
    #[default]
    Measurement,
    /// Rows and columns of the depth matrix `Λ` ([`balance_depths`]), the CVPR'96 scheme.
    Depths,
}

impl Balancing {
    /// The lower-case name used by the CLI and Python (`none`, `measurement`, `depths`).
    pub fn as_str(&self) -> &'static str {
        match self {
            Balancing::None => "none",
            Balancing::Measurement => "measurement",
            Balancing::Depths => "depths",
        }
    }

    /// Parse a name of [`Balancing::as_str`] (case-insensitive).
    pub fn parse(name: &str) -> Option<Self> {
        match name.to_ascii_lowercase().as_str() {
            "none" => Some(Balancing::None),
            "measurement" | "w" => Some(Balancing::Measurement),
            "depths" | "lambda" => Some(Balancing::Depths),
            _ => None,
        }
    }
}

/// Stopping rule of the balancing iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BalanceOptions {
    /// Stop when every scale factor of a sweep is within this of 1 (default `1e-6`).
    pub tolerance: f64,
    /// At most this many sweeps (default 50; the papers observe 2–3 suffice roughly).
    pub max_sweeps: usize,
}

impl Default for BalanceOptions {
    fn default() -> Self {
        BalanceOptions {
            tolerance: 1e-6,
            max_sweeps: 50,
        }
    }
}

/// What a balancing did.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct BalanceReport {
    /// Sweeps run (one sweep rescales all columns, then all rows).
    pub sweeps: usize,
    /// Largest `|factor − 1|` of the last sweep.
    pub last_change: f64,
    /// Whether `last_change ≤ tolerance` was reached within `max_sweeps`.
    pub converged: bool,
}

impl BalanceReport {
    /// The report of no balancing at all.
    pub fn none() -> Self {
        BalanceReport {
            sweeps: 0,
            last_change: 0.0,
            converged: true,
        }
    }
}

/// Scale factors that balance a matrix whose blocks have the squared norms `norms`.
#[derive(Debug, Clone, PartialEq)]
pub struct BalanceScales {
    /// One factor per row block (image).
    pub rows: Vec<f64>,
    /// One factor per column block (point, or line).
    pub cols: Vec<f64>,
    /// What the iteration did.
    pub report: BalanceReport,
}

/// Balancing factors from the block squared norms alone: `norms[(i, b)]` is the squared norm
/// of block `(i, b)` of the matrix to balance, which after scaling becomes
/// `rows[i]² cols[b]² norms[(i, b)]`. Alternately (columns first, as in the papers) each column
/// block is brought to squared norm `col_target` and each row block to `row_target` (the two
/// totals must agree for a fixed point to exist), until every factor of a sweep is within
/// `opts.tolerance` of 1.
///
/// A sweep costs `O(rows · cols)` of the (small) norm matrix and never touches the matrix
/// itself: balancing `W` (`3m × n`) works on its `m × n` matrix of triplet norms.
pub fn balance_scales(
    norms: MatRef<'_, f64>,
    row_target: f64,
    col_target: f64,
    opts: &BalanceOptions,
    what: &str,
) -> Result<BalanceScales> {
    let (rows, cols) = norms.shape();
    if !(opts.tolerance.is_finite() && opts.tolerance > 0.0) || opts.max_sweeps == 0 {
        return Err(MvgError::argument(
            "balance options",
            format!(
                "tolerance must be finite and > 0 and max_sweeps ≥ 1, got {} and {}",
                opts.tolerance, opts.max_sweeps
            ),
        ));
    }
    if rows == 0 || cols == 0 {
        return Err(MvgError::argument(what, "nothing to balance"));
    }
    let bad = (0..cols).find_map(|b| {
        let col = norms.col(b);
        (0..rows)
            .find(|&i| !(col[i].is_finite() && col[i] >= 0.0))
            .map(|i| (i, b))
    });
    if let Some((i, b)) = bad {
        return Err(MvgError::argument(
            what,
            format!("block ({i}, {b}) is not finite"),
        ));
    }
    // Work on the squared factors: the block norms scale with r_i² c_b².
    let mut r2 = Col::<f64>::ones(rows);
    let mut c2 = Col::<f64>::ones(cols);
    let (mut col_sums, mut row_sums) = (Col::<f64>::zeros(cols), Col::<f64>::zeros(rows));
    let mut report = BalanceReport {
        sweeps: 0,
        last_change: f64::INFINITY,
        converged: false,
    };
    while report.sweeps < opts.max_sweeps {
        // |√f − 1| is largest at the extreme factors, so only those are kept.
        let (mut low, mut high) = (f64::INFINITY, 0.0f64);
        times(norms.transpose(), &r2, &mut col_sums);
        for (b, (c, sum)) in c2.iter_mut().zip(col_sums.iter()).enumerate() {
            let sq = *c * sum;
            if sq <= 0.0 {
                return Err(MvgError::degenerate(
                    format!("{what}: column block {b} is zero (a point with all depths zero)"),
                    "remove the point or re-estimate its depths from better-conditioned view pairs",
                ));
            }
            let f2 = col_target / sq;
            (low, high) = (low.min(f2), high.max(f2));
            *c *= f2;
        }
        times(norms, &c2, &mut row_sums);
        for (i, (r, sum)) in r2.iter_mut().zip(row_sums.iter()).enumerate() {
            let sq = *r * sum;
            if sq <= 0.0 {
                return Err(MvgError::degenerate(
                    format!("{what}: row block {i} is zero (an image with all depths zero)"),
                    "check that the image's fundamental matrix and epipole are not degenerate",
                ));
            }
            let f2 = row_target / sq;
            (low, high) = (low.min(f2), high.max(f2));
            *r *= f2;
        }
        report.sweeps += 1;
        report.last_change = (low.sqrt() - 1.0).abs().max((high.sqrt() - 1.0).abs());
        if report.last_change <= opts.tolerance {
            report.converged = true;
            break;
        }
    }
    Ok(BalanceScales {
        rows: r2.iter().map(|v| v.sqrt()).collect(),
        cols: c2.iter().map(|v| v.sqrt()).collect(),
        report,
    })
}

/// `out = a b` (faer's sequential kernel).
fn times(a: MatRef<'_, f64>, b: &Col<f64>, out: &mut Col<f64>) {
    matmul(
        out.as_mat_mut(),
        Accum::Replace,
        a,
        b.as_mat(),
        1.0,
        Par::Seq,
    );
}

/// Balance `a` in place by blocks of `row_block × col_block` entries (see [`balance_scales`]).
fn balance_blocks(
    mut a: MatMut<'_, f64>,
    row_block: usize,
    col_block: usize,
    targets: (f64, f64),
    opts: &BalanceOptions,
    what: &str,
) -> Result<BalanceReport> {
    let (rows, cols) = a.shape();
    if rows == 0 || cols == 0 || rows % row_block != 0 || cols % col_block != 0 {
        return Err(MvgError::argument(
            what,
            format!(
                "a {rows}×{cols} matrix does not split into {row_block}-row and {col_block}-column blocks"
            ),
        ));
    }
    // A non-finite entry makes its block's norm non-finite, which `balance_scales` refuses.
    let norms = faer::Mat::from_fn(rows / row_block, cols / col_block, |i, b| {
        a.as_ref()
            .submatrix(i * row_block, b * col_block, row_block, col_block)
            .squared_norm_l2()
    });
    let s = balance_scales(norms.as_ref(), targets.0, targets.1, opts, what)?;
    for c in 0..cols {
        for r in 0..rows {
            a[(r, c)] *= s.rows[r / row_block] * s.cols[c / col_block];
        }
    }
    Ok(s.report)
}

/// Balance the rescaled measurement matrix `W` (`3m × k`) in place: each group of
/// `column_group` consecutive columns (1 for points, 2 for the via-point pair of a line) to
/// unit squared norm, then each row triplet (image) to squared norm `g / m` (`g = k /
/// column_group` groups), repeated until every factor of a sweep is within `opts.tolerance`
/// of 1.
///
/// The papers scale both to 1, which differs only by one global factor (irrelevant to the
/// factorization) but has no fixed point unless `g = m`; with these targets both sums equal
/// `g` and the iteration converges. Errors: a shape that does not split into triplets and
/// groups or a non-finite entry (invalid input); a zero column group or row triplet
/// (degenerate).
pub fn balance_measurement(
    w: MatMut<'_, f64>,
    column_group: usize,
    opts: &BalanceOptions,
) -> Result<BalanceReport> {
    if column_group == 0 {
        return Err(MvgError::argument("column_group", "must be at least 1"));
    }
    let (rows, cols) = w.shape();
    let row_target = (cols / column_group.max(1)) as f64 / (rows / 3).max(1) as f64;
    balance_blocks(
        w,
        3,
        column_group,
        (row_target, 1.0),
        opts,
        "measurement matrix",
    )
}

/// Balance the depth matrix `Λ` (`m × n`, `λ_ip` of point `p` in image `i`) in place: each
/// column to length `√m`, then each row to length `√n`, repeated until every factor of a sweep
/// is within `opts.tolerance` of 1; all depths are then of order 1.
///
/// Errors as [`balance_measurement`].
pub fn balance_depths(lambda: MatMut<'_, f64>, opts: &BalanceOptions) -> Result<BalanceReport> {
    let (m, n) = lambda.shape();
    balance_blocks(lambda, 1, 1, (n as f64, m as f64), opts, "depth matrix")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::to_faer;
    use nalgebra::DMatrix;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random(rows: usize, cols: usize, seed: u64) -> DMatrix<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        // Entries spread over six orders of magnitude by row and column factors.
        let r: Vec<f64> = (0..rows)
            .map(|_| 10f64.powf(rng.random_range(-3.0..3.0)))
            .collect();
        let c: Vec<f64> = (0..cols)
            .map(|_| 10f64.powf(rng.random_range(-3.0..3.0)))
            .collect();
        DMatrix::from_fn(rows, cols, |i, j| {
            r[i] * c[j] * rng.random_range(0.5..1.5) * if rng.random::<bool>() { 1.0 } else { -1.0 }
        })
    }

    /// `balance_measurement` on a nalgebra matrix (column-major, viewed in place).
    fn balance_nalgebra(
        w: &mut DMatrix<f64>,
        group: usize,
        opts: &BalanceOptions,
    ) -> Result<BalanceReport> {
        let (rows, cols) = w.shape();
        balance_measurement(
            MatMut::from_column_major_slice_mut(w.as_mut_slice(), rows, cols),
            group,
            opts,
        )
    }

    #[test]
    fn measurement_balancing_equalizes_triplets_and_columns() {
        for group in [1, 2] {
            let mut w = random(3 * 7, 40, 3 + group as u64);
            let before = w.clone();
            let opts = BalanceOptions::default();
            let rep = balance_nalgebra(&mut w, group, &opts).unwrap();
            assert!(rep.converged && rep.sweeps >= 2, "{rep:?}");
            let target = (40 / group) as f64 / 7.0;
            for i in 0..7 {
                let sq = w.rows(3 * i, 3).norm_squared();
                assert!((sq - target).abs() < 1e-12 * target, "triplet {i}: {sq}");
            }
            for b in 0..40 / group {
                let sq = w.columns(b * group, group).norm_squared();
                assert!((sq - 1.0).abs() < 4.0 * opts.tolerance, "group {b}: {sq}");
            }
            // Only row-triplet and column-group rescalings: w = D_r before D_c.
            for c in 0..40 {
                for i in 0..7 {
                    let ratios: Vec<f64> = (0..3)
                        .map(|k| w[(3 * i + k, c)] / before[(3 * i + k, c)])
                        .collect();
                    assert!(ratios.iter().all(|r| *r > 0.0));
                    assert!((ratios[0] - ratios[2]).abs() < 1e-12 * ratios[0]);
                }
                if group == 2 && c % 2 == 0 {
                    let r0 = w[(0, c)] / before[(0, c)];
                    let r1 = w[(0, c + 1)] / before[(0, c + 1)];
                    assert!((r0 - r1).abs() < 1e-12 * r0, "line columns share a factor");
                }
            }
        }
    }

    #[test]
    fn depth_balancing_gives_rows_of_length_sqrt_n_and_columns_sqrt_m() {
        let (m, n) = (9, 30);
        let mut l = to_faer(&random(m, n, 11));
        let rep = balance_depths(l.as_mut(), &BalanceOptions::default()).unwrap();
        assert!(rep.converged, "{rep:?}");
        for i in 0..m {
            let sq = l.row(i).squared_norm_l2();
            assert!((sq - n as f64).abs() < 1e-10 * n as f64, "row {i}: {sq}");
        }
        for p in 0..n {
            let sq = l.col(p).squared_norm_l2();
            assert!((sq - m as f64).abs() < 1e-5 * m as f64, "column {p}: {sq}");
        }
        // Balanced input is a fixed point.
        let again = balance_depths(l.clone().as_mut(), &BalanceOptions::default()).unwrap();
        assert!(again.sweeps <= 2, "{again:?}");
    }

    #[test]
    fn zero_or_bad_blocks_are_refused() {
        let mut w = random(6, 5, 1);
        w.column_mut(2).fill(0.0);
        let e = balance_nalgebra(&mut w, 1, &BalanceOptions::default()).unwrap_err();
        assert!(matches!(e, MvgError::Degenerate { .. }), "{e}");
        let mut w = random(6, 5, 1);
        assert!(balance_nalgebra(&mut w, 2, &BalanceOptions::default()).is_err());
        let mut w = random(7, 4, 1);
        assert!(balance_nalgebra(&mut w, 1, &BalanceOptions::default()).is_err());
        let mut w = random(6, 4, 1);
        w[(1, 1)] = f64::NAN;
        assert!(balance_nalgebra(&mut w, 1, &BalanceOptions::default()).is_err());
        let bad = BalanceOptions {
            tolerance: 0.0,
            max_sweeps: 5,
        };
        assert!(balance_depths(to_faer(&random(3, 4, 2)).as_mut(), &bad).is_err());
        assert_eq!(Balancing::parse("Depths"), Some(Balancing::Depths));
        assert_eq!(Balancing::parse("x"), None);
    }
}
