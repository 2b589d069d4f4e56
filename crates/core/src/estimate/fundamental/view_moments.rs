//! The normalized 8-point algorithm for many pairs of the same images: each image is
//! standardized once, and a pair's normal matrix is one product of the two images' tables of
//! standardized quadratic monomials.
//!
//! The 8-point normal matrix of a pair is `Σ_k r_k r_kᵀ` with `r_k = a_k ⊗ b_k`
//! (`a = T_j x_j`, `b = T_i x_i`, Hartley frames), and entry `(3p+q, 3r+s)` is
//! `Σ_k a_p a_r b_q b_s`, a sum of products of one quadratic monomial of `a` with one of `b`
//! ([`super::eight_point::epipolar_normal_matrix`]). The monomials of `(u, v, 1)` are
//! `[u², uv, u, v², v, 1]`; the five that are not constant are stored per image as contiguous
//! columns, so the `6 × 6` table of sums is one `5 × n` by `n × 5` product plus the column
//! sums. The standardization of each image is computed once; a table is cheap to make
//! again, so a caller fitting a chain (each image in about two pairs) makes the tables as its
//! pairs need them (consecutive pairs sharing one), in reused, cache-resident buffers, rather
//! than holding all images' tables at once, and one fitting many pairs per image tabulates
//! each image once.
//!
//! The fit is the one of [`super::fundamental_8point`]: the same frames and normal matrix
//! (summed in another order, so equal to rounding), the same null vector, rank-2 projection
//! and normalization.

use super::eight_point::{eight_point_to_pixels, linear_fit_with_normal, QUADRATIC_MONOMIAL};
use crate::error::Result;
use crate::geom::{Mat3, Vec2};
use crate::linalg::sum;
use crate::standardize::ImageTransform;
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};
use nalgebra::SMatrix;

/// One image's Hartley frame and the non-constant quadratic monomials of its standardized
/// points.
#[derive(Debug, Clone)]
pub(crate) struct ViewMoments {
    /// Hartley's standardization of the image's points.
    pub transform: ImageTransform,
    /// `n × 5`, column-major: entry `(k, c)` is monomial `c` (`u², uv, u, v², v`) of
    /// standardized point `k`, so each monomial is one contiguous column.
    columns: Vec<f64>,
    /// `Σ_k` of each column.
    sums: [f64; 5],
}

impl ViewMoments {
    /// The table of `points` (errors: all points coincide, as
    /// [`crate::standardize::hartley_of`]).
    #[cfg(test)]
    pub fn new(points: &[Vec2]) -> Result<Self> {
        Ok(Self::in_frame(
            points,
            crate::standardize::hartley_of(points)?,
            Vec::new(),
        ))
    }

    /// The table of `points` in `transform`, which must be
    /// [`hartley_of`](crate::standardize::hartley_of) of the same points
    /// (computed by the caller already) for the fits to be the 8-point's; written into
    /// `buffer`, whose contents are dropped and whose capacity is reused (see
    /// [`ViewMoments::into_buffer`]).
    pub fn in_frame(points: &[Vec2], transform: ImageTransform, buffer: Vec<f64>) -> Self {
        let n = points.len();
        // Column by column, each written once (no zero fill first); the standardized points
        // are recomputed for each column rather than stored.
        let q = || points.iter().map(|p| transform.apply_point(p));
        let mut columns = buffer;
        columns.clear();
        columns.reserve(5 * n);
        columns.extend(q().map(|q| q.x * q.x));
        columns.extend(q().map(|q| q.x * q.y));
        columns.extend(q().map(|q| q.x));
        columns.extend(q().map(|q| q.y * q.y));
        columns.extend(q().map(|q| q.y));
        let sums = std::array::from_fn(|k| sum(&columns[k * n..(k + 1) * n]));
        ViewMoments {
            transform,
            columns,
            sums,
        }
    }

    /// The table's storage, for reuse by [`ViewMoments::in_frame`].
    pub fn into_buffer(self) -> Vec<f64> {
        self.columns
    }

    /// The table as an `n × 5` matrix.
    fn table(&self) -> MatRef<'_, f64> {
        MatRef::from_column_major_slice(&self.columns, self.len(), 5)
    }

    fn len(&self) -> usize {
        self.columns.len() / 5
    }
}

/// `F_ji` (`x_jᵀ F x_i = 0`, pixels, unit norm, largest entry positive) of the correspondences
/// `xi[k] ↔ xj[k]` whose tables are `mi`, `mj`: [`super::fundamental_8point`] without
/// standardizing again. The points must be the ones the tables were made from (at least 8,
/// finite, as many in both).
///
/// Errors: the design has a null space of dimension > 1 (degenerate), as the 8-point.
pub(crate) fn fundamental_8point_tabulated(
    xi: &[Vec2],
    xj: &[Vec2],
    mi: &ViewMoments,
    mj: &ViewMoments,
) -> Result<Mat3> {
    debug_assert!(mi.len() == xi.len() && mj.len() == xj.len() && xi.len() == xj.len());
    let table = moment_table(mi, mj);
    let normal = SMatrix::<f64, 9, 9>::from_fn(|r, c| {
        table[QUADRATIC_MONOMIAL[r / 3][c / 3]][QUADRATIC_MONOMIAL[r % 3][c % 3]]
    });
    let f = linear_fit_with_normal(&normal, xi, xj, None, &mi.transform, &mj.transform);
    eight_point_to_pixels(f, &mi.transform, &mj.transform)
}

/// `table[a][b] = Σ_k A_a(k) B_b(k)` for the monomials `A` of view `j` and `B` of view `i`
/// (the constant monomial is index 5): the `5 × 5` block is the product `Aᵀ B` of the two
/// `n × 5` tables (faer's sequential kernel, so independent of the thread count).
fn moment_table(mi: &ViewMoments, mj: &ViewMoments) -> [[f64; 6]; 6] {
    let mut block = Mat::<f64>::zeros(5, 5);
    matmul(
        block.as_mut(),
        Accum::Replace,
        mj.table().transpose(),
        mi.table(),
        1.0,
        Par::Seq,
    );
    let mut t = [[0.0; 6]; 6];
    for (a, row) in t.iter_mut().enumerate().take(5) {
        for (b, v) in row.iter_mut().enumerate().take(5) {
            *v = block[(a, b)];
        }
        row[5] = mj.sums[a];
    }
    t[5][..5].copy_from_slice(&mi.sums);
    t[5][5] = mi.len() as f64;
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::fundamental::fundamental_8point;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn tabulated_fit_is_the_eight_point_fit() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for n in [8, 9, 50, 2000] {
            let xi: Vec<Vec2> = (0..n)
                .map(|_| Vec2::new(rng.random_range(0.0..640.0), rng.random_range(0.0..480.0)))
                .collect();
            // A rotation-and-shift-like map with noise: a generic, well-posed pair.
            let xj: Vec<Vec2> = xi
                .iter()
                .map(|p| {
                    Vec2::new(
                        0.9 * p.x - 0.1 * p.y + 30.0 + rng.random_range(-2.0..2.0),
                        0.1 * p.x + 0.95 * p.y - 12.0 + rng.random_range(-2.0..2.0),
                    )
                })
                .collect();
            let (mi, mj) = (
                ViewMoments::new(&xi).unwrap(),
                ViewMoments::new(&xj).unwrap(),
            );
            let fast = fundamental_8point_tabulated(&xi, &xj, &mi, &mj).unwrap();
            let plain = fundamental_8point(&xi, &xj).unwrap();
            assert!((fast - plain).norm() < 1e-9, "n = {n}: {fast} vs {plain}");
        }
    }

    #[test]
    fn coincident_points_and_planar_data_fail_as_the_eight_point() {
        let same = vec![Vec2::new(1.0, 2.0); 10];
        assert!(ViewMoments::new(&same).is_err());
        // A homography relates the images: the null space is larger than one.
        let xi: Vec<Vec2> = (0..12)
            .map(|k| Vec2::new((k * 37 % 11) as f64, (k * 13 % 7) as f64))
            .collect();
        let xj: Vec<Vec2> = xi
            .iter()
            .map(|p| Vec2::new(2.0 * p.x + 1.0, p.y - 3.0))
            .collect();
        let (mi, mj) = (
            ViewMoments::new(&xi).unwrap(),
            ViewMoments::new(&xj).unwrap(),
        );
        let fast = fundamental_8point_tabulated(&xi, &xj, &mi, &mj);
        let plain = fundamental_8point(&xi, &xj);
        assert_eq!(fast.is_err(), plain.is_err());
        assert!(fast.is_err());
    }
}
