//! The image points of a factorization, borrowed view by view, and the passes of each
//! iteration over them.
//!
//! Every iteration of the Sturm–Triggs method touches each of the `m n` observations a few
//! times: it builds `W = [λ_ip x_ip]`, reprojects `λ'_ip = x_ipᵀ (P_i X_p) / ‖x_ip‖²`, counts
//! sign changes and measures the image error. Those passes run here on the caller's view-major
//! points (no copy), with each view's rule for taking image distances to pixels (a scale
//! factor for the similarities of the standardizations, a mapping by `T⁻¹` otherwise). The
//! passes run in parallel over the points; every sum is added in point order afterwards, so
//! the figures do not depend on the number of threads.
//!
//! Preconditions (checked once by the public entry points): complete tracks, finite points,
//! none at infinity in its error frame.

use super::iterate::ReprojectionError;
use crate::error::{MvgError, Result};
use crate::geom::{Mat3, Mat34, Vec3, Vec4};
use crate::standardize::ImageTransform;
use faer::Mat;
use rayon::prelude::*;

/// Whether the homogeneous point `y` is at infinity (`|w| ≤ 10⁻¹⁴ ‖y‖`, the test of
/// [`crate::geom::dehom`], here without the square root) or not finite.
fn at_infinity(y: &Vec3) -> bool {
    let sq = y.norm_squared();
    !(sq.is_finite() && y.z * y.z > 1e-28 * sq)
}

/// The first of a view's points `x = T x_px` that is at infinity or not finite where its
/// image error is measured (after `T⁻¹` when `T` is not a similarity), if any.
pub(crate) fn first_at_infinity(view: &[Vec3], transform: &ImageTransform) -> Option<usize> {
    let frame = ErrorFrame::of(transform);
    view.iter()
        .position(|x| at_infinity(&frame.map_pair(x, x).0))
}

/// The first observation at infinity of `x` in point-major order (smallest point, then
/// smallest view) as an invalid-input error, if any.
pub(crate) fn check_at_infinity(
    x: &[Vec<Vec3>],
    transforms: Option<&[ImageTransform]>,
) -> Result<()> {
    let identity = ImageTransform::identity();
    let bad = x
        .iter()
        .enumerate()
        .filter_map(|(i, v)| {
            let t = transforms.map_or(&identity, |t| &t[i]);
            first_at_infinity(v, t).map(|p| (p, i))
        })
        .min();
    match bad {
        Some((p, i)) => Err(MvgError::argument(
            "x",
            format!("point {p} of view {i} is at infinity or not finite"),
        )),
        None => Ok(()),
    }
}

/// How an image error measured between two points of a view's frame (the frame of `x`) is
/// taken to the frame the error is reported in.
#[derive(Debug, Clone, Copy)]
enum ErrorFrame {
    /// A similarity `x = T x_px`: distances in pixels are `k` times distances between the
    /// dehomogenized points of `x`'s frame (`k = 1` without transforms).
    Scaled(f64),
    /// Any other transform: both points are mapped by `T⁻¹` and dehomogenized there.
    Mapped(Mat3),
}

impl ErrorFrame {
    /// For `T = [[A, t], [0ᵀ, c]]` with `A = [[a, −b], [b, a]]`, `dehom(T x_px) = (A u + t) / c`,
    /// so pixel distances are `|c| / √(a² + b²)` times distances in `T`'s frame.
    fn of(t: &ImageTransform) -> Self {
        let m = &t.t;
        let (a, b) = (m[(0, 0)], m[(1, 0)]);
        let similar = m[(2, 0)] == 0.0
            && m[(2, 1)] == 0.0
            && m[(1, 1)] == a
            && m[(0, 1)] == -b
            && m[(2, 2)] != 0.0
            && a.hypot(b) > 0.0;
        if similar {
            ErrorFrame::Scaled(m[(2, 2)].abs() / a.hypot(b))
        } else {
            ErrorFrame::Mapped(t.t_inv)
        }
    }

    /// `y` and `o` (in `x`'s frame) in the error frame, homogeneous (unchanged for a
    /// similarity), with the factor that takes distances there to the reported frame.
    fn map_pair(&self, y: &Vec3, o: &Vec3) -> (Vec3, Vec3, f64) {
        match self {
            ErrorFrame::Scaled(k) => (*y, *o, *k),
            ErrorFrame::Mapped(t) => (t * y, t * o, 1.0),
        }
    }
}

/// The observations `x_ip` (standardized, homogeneous) of complete tracks, borrowed view by
/// view (`x[i][p]`), with each view's rule for its image errors.
#[derive(Debug, Clone)]
pub(crate) struct Observations<'a> {
    x: &'a [Vec<Vec3>],
    /// Per view, how its image errors reach the reported frame (pixels with transforms).
    frames: Vec<ErrorFrame>,
}

/// What one reprojection pass found.
#[derive(Debug, Clone)]
pub(crate) struct Reprojected {
    /// `λ'_ip = x_ipᵀ (P_i X_p) / ‖x_ip‖²` (`m × n`).
    pub depths: Mat<f64>,
    /// Entries with `sign λ'_ip ≠ sign λ_ip` against the reference depths (or a zero on either
    /// side); 0 without a reference.
    pub sign_changes: usize,
    /// Image error of the cameras and points.
    pub error: ReprojectionError,
}

/// One point's share of the reprojection sums.
#[derive(Default)]
struct PointSums {
    sign_changes: usize,
    sum: f64,
    sum_sq: f64,
    max: f64,
    at_infinity: usize,
}

impl<'a> Observations<'a> {
    /// `x[i][p]` (`m ≥ 1` views of the same `n` points, none at infinity in its error frame).
    /// With `transforms` (`x = T_i x_px`, one per view) image errors are in pixels, otherwise
    /// in the frame of `x`.
    pub fn new(x: &'a [Vec<Vec3>], transforms: Option<&[ImageTransform]>) -> Self {
        let frames = match transforms {
            Some(t) => t.iter().map(ErrorFrame::of).collect(),
            None => vec![ErrorFrame::Scaled(1.0); x.len()],
        };
        Observations { x, frames }
    }

    fn shape(&self) -> (usize, usize) {
        (self.x.len(), self.x.first().map_or(0, Vec::len))
    }

    /// With `scales = (r, c)`, the rescaled depths `λ'_ip = (r_i c_p) λ_ip` and
    /// `W = [λ'_ip x_ip]` (`3m × n`, faer); without, `λ` and `W = [λ_ip x_ip]`.
    pub fn balanced_measurement(
        &self,
        depths: &Mat<f64>,
        scales: Option<(&[f64], &[f64])>,
    ) -> (Mat<f64>, Mat<f64>) {
        let (m, n) = self.shape();
        let mut l = depths.clone();
        if let Some((r, c)) = scales {
            for (p, cp) in c.iter().enumerate() {
                let col = l.col_as_slice_mut(p);
                col.iter_mut().zip(r).for_each(|(v, ri)| *v *= ri * cp);
            }
        }
        let mut w = Mat::<f64>::zeros(3 * m, n);
        for p in 0..n {
            let col = w.col_as_slice_mut(p);
            for ((t, lam), view) in col.chunks_exact_mut(3).zip(l.col_as_slice(p)).zip(self.x) {
                t.copy_from_slice((view[p] * *lam).as_slice());
            }
        }
        (l, w)
    }

    /// `‖λ_ip x_ip‖²` (`m × n`): the squared norms of the row triplets of each column of
    /// `W = [λ_ip x_ip]`, without forming `W`.
    pub fn triplet_norms(&self, depths: &Mat<f64>) -> Mat<f64> {
        let mut norms = depths.clone();
        for p in 0..norms.ncols() {
            let col = norms.col_as_slice_mut(p);
            for (v, view) in col.iter_mut().zip(self.x) {
                *v = *v * *v * view[p].norm_squared();
            }
        }
        norms
    }

    /// Reproject the cameras `P_i` and points `X_p` (in the frame of `x`): the depths
    /// `λ'_ip`, their sign changes against `reference` (when given, `m × n`) and the image
    /// error in the frame fixed by [`Observations::new`]. The counts must match the points'.
    pub fn reproject(
        &self,
        cameras: &[Mat34],
        points: &[Vec4],
        reference: Option<&Mat<f64>>,
    ) -> Reprojected {
        let (m, n) = self.shape();
        let mut depths = Mat::<f64>::zeros(m, n);
        let sums: Vec<PointSums> = depths
            .par_col_iter_mut()
            .zip(points)
            .enumerate()
            .map(|(p, (col, xw))| {
                let mut s = PointSums::default();
                let was = reference.map(|r| r.col_as_slice(p));
                let col = col.try_as_col_major_mut().expect("unit row stride");
                let views = self.x.iter().zip(&self.frames).zip(cameras);
                for (i, (d, ((view, frame), camera))) in
                    col.as_slice_mut().iter_mut().zip(views).enumerate()
                {
                    let (y, o) = (camera * xw, &view[p]);
                    *d = o.dot(&y) / o.norm_squared();
                    // `b`, an observation, is not at infinity (a precondition); `a` may be.
                    let (a, b, k) = frame.map_pair(&y, o);
                    if at_infinity(&a) {
                        s.at_infinity += 1;
                    } else {
                        // ‖a.xy/a.z − b.xy/b.z‖ with one division.
                        let e = k * (a.xy() * b.z - b.xy() * a.z).norm() / (a.z * b.z).abs();
                        s.sum += e;
                        s.sum_sq += e * e;
                        s.max = s.max.max(e);
                    }
                    if let Some(w) = was {
                        let kept = d.signum() == w[i].signum() && *d != 0.0 && w[i] != 0.0;
                        s.sign_changes += usize::from(!kept);
                    }
                }
                s
            })
            .collect();
        let total = sums.iter().fold(PointSums::default(), |mut t, s| {
            t.sign_changes += s.sign_changes;
            t.sum += s.sum;
            t.sum_sq += s.sum_sq;
            t.max = t.max.max(s.max);
            t.at_infinity += s.at_infinity;
            t
        });
        let v = (m * n).max(1) as f64;
        let error = if total.at_infinity > 0 {
            ReprojectionError {
                mean: f64::INFINITY,
                rms: f64::INFINITY,
                max: f64::INFINITY,
                at_infinity: total.at_infinity,
            }
        } else {
            ReprojectionError {
                mean: total.sum / v,
                rms: (total.sum_sq / v).sqrt(),
                max: total.max,
                at_infinity: 0,
            }
        };
        Reprojected {
            depths,
            sign_changes: total.sign_changes,
            error,
        }
    }
}

/// The one shape check of complete tracks `x[i][p]`: `(m, n)` for at least `min_views` views
/// of the same `n ≥ min_points` points. Errors (invalid input) name what `what` computes and
/// the view whose count differs.
pub(crate) fn track_shape<T>(
    x: &[Vec<T>],
    min_views: usize,
    min_points: usize,
    what: &str,
) -> Result<(usize, usize)> {
    let m = x.len();
    if m < min_views {
        return Err(MvgError::argument(
            "x",
            format!("{what} needs at least {min_views} views, got {m}"),
        ));
    }
    let n = x.first().map_or(0, Vec::len);
    if let Some(i) = x.iter().position(|v| v.len() != n) {
        return Err(MvgError::argument(
            "x",
            format!(
                "view {i} has {} points but view 0 has {n}: tracks must be complete",
                x[i].len()
            ),
        ));
    }
    if n < min_points {
        return Err(MvgError::argument(
            "x",
            format!("{what} needs at least {min_points} points, got {n}"),
        ));
    }
    Ok((m, n))
}

/// The smallest share of a view (row) and of a point (column) of a depth matrix: each one's
/// norm over the mean of those norms, with where it is (the first on ties; 0 when the mean is
/// 0), as `((view share, view), (point share, point))`.
pub(crate) type DepthShares = ((f64, usize), (f64, usize));

/// The [`DepthShares`] of the depths `l` (`m × n`).
pub(crate) fn depth_shares(l: &Mat<f64>) -> DepthShares {
    let mut rows = vec![0.0; l.nrows()];
    let mut cols = Vec::with_capacity(l.ncols());
    for p in 0..l.ncols() {
        let c = l.col_as_slice(p);
        rows.iter_mut().zip(c).for_each(|(r, v)| *r += v * v);
        cols.push(l.col(p).squared_norm_l2().sqrt());
    }
    rows.iter_mut().for_each(|r| *r = r.sqrt());
    (smallest_share(&rows), smallest_share(&cols))
}

/// The smallest of `norms` over their mean, and where it is (the first on ties); 0 when the
/// mean is 0.
fn smallest_share(norms: &[f64]) -> (f64, usize) {
    let mean = norms.iter().sum::<f64>() / norms.len().max(1) as f64;
    let (at, low) =
        norms.iter().enumerate().fold(
            (0, f64::INFINITY),
            |(k, v), (j, &s)| if s < v { (j, s) } else { (k, v) },
        );
    if mean > 0.0 {
        (low / mean, at)
    } else {
        (0.0, at)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// `m` views of `n` points `(u, v, w)`, `u, v ∈ [−1, 1)`, `w ∈ [0.5, 1.5)`.
    fn random_views(rng: &mut ChaCha8Rng, m: usize, n: usize) -> Vec<Vec<Vec3>> {
        (0..m)
            .map(|_| {
                (0..n)
                    .map(|_| {
                        Vec3::new(
                            rng.random_range(-1.0..1.0),
                            rng.random_range(-1.0..1.0),
                            rng.random_range(0.5..1.5),
                        )
                    })
                    .collect()
            })
            .collect()
    }

    /// Of several observations at infinity or not finite, the first in point-major order is
    /// named (smallest point, then smallest view).
    #[test]
    fn first_observation_at_infinity_is_named_in_point_major_order() {
        let mut x = vec![vec![Vec3::new(0.1, 0.2, 1.0); 400]; 6];
        x[0][300].z = 0.0;
        x[5][10].z = 0.0;
        x[2][10] = Vec3::new(f64::NAN, 0.0, 1.0);
        let e = check_at_infinity(&x, None).unwrap_err().to_string();
        assert!(e.contains("point 10 of view 2"), "{e}");
        assert!(crate::factorize::reprojection_error(&[], &[], &[], None).is_err());
    }

    /// The reprojected depths and the mean image error are the direct formulas, for
    /// similarity frames and with a general affine frame.
    #[test]
    fn reprojection_is_the_direct_formula() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (m, n) = (7usize, 600usize);
        let x = random_views(&mut rng, m, n);
        let cams: Vec<Mat34> = (0..m)
            .map(|_| {
                let mut c = Mat34::from_fn(|_, _| rng.random_range(-1.0..1.0));
                c[(2, 3)] = 3.0;
                c
            })
            .collect();
        let pts: Vec<Vec4> = (0..n)
            .map(|_| {
                let mut v = Vec4::from_fn(|_, _| rng.random_range(-0.5..0.5));
                v.w = 1.0;
                v
            })
            .collect();
        let similar: Vec<ImageTransform> = (0..m)
            .map(|i| {
                ImageTransform::scale_about(
                    0.01 * (i + 1) as f64,
                    crate::geom::Vec2::new(300.0, 200.0),
                )
            })
            .collect();
        let mut sheared = similar.clone();
        let t = Mat3::new(0.02, 0.005, -3.0, 0.001, 0.015, -2.0, 0.0, 0.0, 1.0);
        sheared[3] = ImageTransform {
            t,
            t_inv: t.try_inverse().unwrap(),
        };
        for transforms in [similar, sheared] {
            let r = Observations::new(&x, Some(&transforms)).reproject(&cams, &pts, None);
            let mut sum = 0.0;
            for (i, view) in x.iter().enumerate() {
                for (p, o) in view.iter().enumerate() {
                    let y = cams[i] * pts[p];
                    let d = o.dot(&y) / o.norm_squared();
                    assert!(
                        (r.depths[(i, p)] - d).abs() <= 1e-12 * d.abs(),
                        "({i}, {p})"
                    );
                    let (a, b) = (transforms[i].t_inv * y, transforms[i].t_inv * o);
                    sum += (a.xy() / a.z - b.xy() / b.z).norm();
                }
            }
            let mean = sum / (m * n) as f64;
            assert!(
                (r.error.mean - mean).abs() <= 1e-11 * mean,
                "{} vs {mean}",
                r.error.mean
            );
            assert_eq!(r.error.at_infinity, 0);
        }
    }

    /// The depth shares are each view's and each point's norm over the mean of those norms,
    /// the smallest and where it is.
    #[test]
    fn depth_shares_are_the_smallest_norms_over_their_mean() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        for (m, n) in [(2usize, 6usize), (5, 257), (9, 700)] {
            let mut l = Mat::from_fn(m, n, |_, _| rng.random_range(0.5..2.0));
            // A weak view and a weak point, away from the first of each.
            l.row_mut(m - 1).iter_mut().for_each(|v| *v *= 0.01);
            l.col_mut(n / 2 + 1).iter_mut().for_each(|v| *v *= 0.02);
            let norm = |v: Vec<f64>| v.iter().map(|a| a * a).sum::<f64>().sqrt();
            let rows: Vec<f64> = (0..m)
                .map(|i| norm((0..n).map(|p| l[(i, p)]).collect()))
                .collect();
            let cols: Vec<f64> = (0..n)
                .map(|p| norm((0..m).map(|i| l[(i, p)]).collect()))
                .collect();
            let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
            let ((vs, va), (ps, pa)) = depth_shares(&l);
            assert_eq!((va, pa), (m - 1, n / 2 + 1), "{m} × {n}");
            assert!((vs - rows[m - 1] / mean(&rows)).abs() <= 1e-14, "{vs}");
            assert!((ps - cols[n / 2 + 1] / mean(&cols)).abs() <= 1e-14, "{ps}");
        }
        assert_eq!(depth_shares(&Mat::zeros(3, 0)), ((0.0, 0), (0.0, 0)));
    }

    /// `W`, the rescaled depths and the triplet norms are the entrywise formulas.
    #[test]
    fn measurement_and_triplet_norms_are_the_entrywise_formulas() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for (m, n) in [(3usize, 7usize), (17, 300)] {
            let x: Vec<Vec<Vec3>> = (0..m)
                .map(|_| {
                    (0..n)
                        .map(|_| Vec3::from_fn(|_, _| rng.random_range(0.5..1.5)))
                        .collect()
                })
                .collect();
            let depths = Mat::from_fn(m, n, |_, _| rng.random_range(-2.0..2.0));
            let r: Vec<f64> = (0..m).map(|_| rng.random_range(0.5..2.0)).collect();
            let c: Vec<f64> = (0..n).map(|_| rng.random_range(0.5..2.0)).collect();
            let obs = Observations::new(&x, None);
            let (l, w) = obs.balanced_measurement(&depths, Some((&r, &c)));
            let norms = obs.triplet_norms(&depths);
            for i in 0..m {
                for p in 0..n {
                    let lam = depths[(i, p)] * (r[i] * c[p]);
                    assert_eq!(l[(i, p)], lam, "m = {m}, ({i}, {p})");
                    for k in 0..3 {
                        assert_eq!(w[(3 * i + k, p)], lam * x[i][p][k], "m = {m}");
                    }
                    let d = depths[(i, p)];
                    assert_eq!(norms[(i, p)], d * d * x[i][p].norm_squared(), "m = {m}");
                }
            }
        }
    }
}
