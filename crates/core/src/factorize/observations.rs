//! The image points of a factorization laid out for the passes of each iteration.
//!
//! Every iteration of the Sturm–Triggs method touches each of the `m n` observations a few
//! times: it builds `W = [λ_ip x_ip]`, reads the balanced depths back, reprojects
//! `λ'_ip = x_ipᵀ (P_i X_p) / ‖x_ip‖²`, counts sign changes and measures the image error. Those
//! passes run here on point-major arrays fixed once per run: the stacked points
//! `x̄_p = (x_1p; …; x_mp)` (which is column `p` of `W` for unit depths), `1 / ‖x_ip‖²`, and the
//! observed points dehomogenized in the frame the image error is measured in. A pass over the
//! observations is then one sweep down contiguous memory, in parallel over fixed blocks of
//! points whose partial sums are added in block order, so that every figure is bit-identical
//! for any number of threads.

use super::iterate::ReprojectionError;
use crate::error::{MvgError, Result};
use crate::geom::{Mat3, Mat34, Vec3, Vec4};
use crate::standardize::ImageTransform;
use nalgebra::DMatrix;
use rayon::prelude::*;

/// Points per block of a parallel pass (fixed, so that the summation order is too).
const POINT_BLOCK: usize = 256;

/// `(u/w, v/w)` of `y`, or `None` when `y` is at infinity (`|w| ≤ 10⁻¹⁴ ‖y‖`, the test of
/// [`crate::geom::dehom`], here without the square root) or not finite.
#[inline]
fn dehom(y: &Vec3) -> Option<[f64; 2]> {
    let sq = y.norm_squared();
    if !sq.is_finite() || y.z * y.z <= 1e-28 * sq {
        None
    } else {
        let r = 1.0 / y.z;
        Some([y.x * r, y.y * r])
    }
}

/// The observations `x_ip` (standardized, homogeneous) of complete tracks, point-major.
#[derive(Debug, Clone)]
pub(crate) struct Observations {
    m: usize,
    n: usize,
    /// `3m × n`, column-major: column `p` stacks `x_1p … x_mp`.
    stacked: Vec<f64>,
    /// `m × n`, column-major: `1 / ‖x_ip‖²`.
    inv_sq: Vec<f64>,
    /// `m × n`, column-major: `dehom(T_i⁻¹ x_ip)` (or `dehom(x_ip)` without transforms).
    seen: Vec<[f64; 2]>,
    /// `T_i⁻¹`, when the image error is measured in pixels.
    to_frame: Option<Vec<Mat3>>,
}

/// What one reprojection pass found.
#[derive(Debug, Clone)]
pub(crate) struct Reprojected {
    /// `λ'_ip = x_ipᵀ (P_i X_p) / ‖x_ip‖²` (`m × n`).
    pub depths: DMatrix<f64>,
    /// Entries with `sign λ'_ip ≠ sign λ_ip` against the reference depths (or a zero on either
    /// side); 0 without a reference.
    pub sign_changes: usize,
    /// Image error of the cameras and points.
    pub error: ReprojectionError,
}

/// Partial results of one block of points.
struct BlockSums {
    sign_changes: usize,
    sum: f64,
    sum_sq: f64,
    max: f64,
    at_infinity: usize,
}

impl Observations {
    /// Lay out `x[i][p]` (`m` views of the same `n` points). With `transforms` (`x = T_i x_px`,
    /// one per view) image errors are in pixels, otherwise in the frame of `x`.
    ///
    /// Errors: a ragged `x`, a transform count that is not `m`, or an observation at infinity
    /// (invalid input).
    pub fn new(x: &[Vec<Vec3>], transforms: Option<&[ImageTransform]>) -> Result<Self> {
        let m = x.len();
        let n = complete_point_count(x)?;
        if let Some(t) = transforms {
            if t.len() != m {
                return Err(MvgError::argument(
                    "transforms",
                    format!("expected one per view ({m}), got {}", t.len()),
                ));
            }
        }
        let to_frame: Option<Vec<Mat3>> = transforms.map(|t| t.iter().map(|t| t.t_inv).collect());
        let mut stacked = vec![0.0; 3 * m * n];
        let mut inv_sq = vec![0.0; m * n];
        let mut seen = vec![[0.0; 2]; m * n];
        // Point-major writes, in parallel over blocks of points; the reads gather across the
        // views. The first observation at infinity (in point-major order) is reported.
        let bad = stacked
            .par_chunks_mut(3 * m * POINT_BLOCK)
            .zip(inv_sq.par_chunks_mut(m * POINT_BLOCK))
            .zip(seen.par_chunks_mut(m * POINT_BLOCK))
            .enumerate()
            .map(|(b, ((st, inv), se))| {
                let (p0, len) = (b * POINT_BLOCK, inv.len() / m.max(1));
                let mut bad: Option<(usize, usize)> = None;
                // View by view, reading each view's points in order.
                for (i, view) in x.iter().enumerate() {
                    for (q, xp) in view[p0..p0 + len].iter().enumerate() {
                        let at = q * m + i;
                        st[3 * at..3 * at + 3].copy_from_slice(xp.as_slice());
                        inv[at] = 1.0 / xp.norm_squared();
                        let framed = match &to_frame {
                            Some(t) => t[i] * xp,
                            None => *xp,
                        };
                        match dehom(&framed) {
                            Some(v) => se[at] = v,
                            None => {
                                if bad.is_none_or(|(bi, bp)| (p0 + q, i) < (bp, bi)) {
                                    bad = Some((i, p0 + q));
                                }
                            }
                        }
                    }
                }
                bad
            })
            .collect::<Vec<_>>()
            .into_iter()
            .flatten()
            .next();
        if let Some((i, p)) = bad {
            return Err(MvgError::argument(
                "x",
                format!("point {p} of view {i} is at infinity or not finite"),
            ));
        }
        Ok(Observations {
            m,
            n,
            stacked,
            inv_sq,
            seen,
            to_frame,
        })
    }

    /// `W = [λ_ip x_ip]` (`3m × n`) for depths `λ` (`m × n`).
    pub fn measurement(&self, depths: &DMatrix<f64>) -> DMatrix<f64> {
        let mut w = self.stacked.clone();
        for (triple, l) in w.chunks_exact_mut(3).zip(depths.as_slice()) {
            triple.iter_mut().for_each(|v| *v *= l);
        }
        DMatrix::from_vec(3 * self.m, self.n, w)
    }

    /// The depths of a matrix `W` (`3m × n`) along the observations,
    /// `λ_ip = x_ipᵀ W_ip / ‖x_ip‖²` (exact when `W_ip` is a multiple of `x_ip`, as after
    /// balancing).
    pub fn depths_of(&self, w: &DMatrix<f64>) -> DMatrix<f64> {
        let data: Vec<f64> = w
            .as_slice()
            .chunks_exact(3)
            .zip(self.stacked.chunks_exact(3))
            .zip(&self.inv_sq)
            .map(|((a, b), s)| (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) * s)
            .collect();
        DMatrix::from_vec(self.m, self.n, data)
    }

    /// Reproject the cameras `P_i` and points `X_p` (in the frame of `x`): the depths
    /// `λ'_ip`, their sign changes against `reference` (when given, `m × n`) and the image
    /// error in the frame fixed by [`Observations::new`].
    pub fn reproject(
        &self,
        cameras: &[Mat34],
        points: &[Vec4],
        reference: Option<&DMatrix<f64>>,
    ) -> Result<Reprojected> {
        let (m, n) = (self.m, self.n);
        if cameras.len() != m || points.len() != n {
            return Err(MvgError::argument(
                "x",
                format!(
                    "{} cameras and {} points do not match the image points ({m} views of {n} points)",
                    cameras.len(),
                    points.len()
                ),
            ));
        }
        if let Some(r) = reference {
            if r.shape() != (m, n) {
                return Err(MvgError::argument(
                    "depths",
                    format!("expected {m}×{n} reference depths, got {:?}", r.shape()),
                ));
            }
        }
        let framed: Vec<Mat34> = match &self.to_frame {
            Some(t) => cameras.iter().zip(t).map(|(p, t)| t * p).collect(),
            None => cameras.to_vec(),
        };
        let mut depths = vec![0.0; m * n];
        let sums: Vec<BlockSums> = depths
            .par_chunks_mut(m * POINT_BLOCK)
            .enumerate()
            .map(|(b, out)| {
                let mut s = BlockSums {
                    sign_changes: 0,
                    sum: 0.0,
                    sum_sq: 0.0,
                    max: 0.0,
                    at_infinity: 0,
                };
                let p0 = b * POINT_BLOCK;
                // Point by point: the observations are stored point-major.
                for (q, col) in out.chunks_exact_mut(m).enumerate() {
                    let xw = &points[p0 + q];
                    for (i, (d, (cam, cam_f))) in
                        col.iter_mut().zip(cameras.iter().zip(&framed)).enumerate()
                    {
                        let at = (p0 + q) * m + i;
                        let y = cam * xw;
                        let xs = &self.stacked[3 * at..3 * at + 3];
                        let d = {
                            *d = (xs[0] * y.x + xs[1] * y.y + xs[2] * y.z) * self.inv_sq[at];
                            *d
                        };
                        if let Some(r) = reference {
                            let was = r.as_slice()[at];
                            if !(d.signum() == was.signum() && d != 0.0 && was != 0.0) {
                                s.sign_changes += 1;
                            }
                        }
                        let yf = if self.to_frame.is_some() {
                            cam_f * xw
                        } else {
                            y
                        };
                        match dehom(&yf) {
                            Some(v) => {
                                let seen = self.seen[at];
                                let e =
                                    ((v[0] - seen[0]).powi(2) + (v[1] - seen[1]).powi(2)).sqrt();
                                s.sum += e;
                                s.sum_sq += e * e;
                                s.max = s.max.max(e);
                            }
                            None => s.at_infinity += 1,
                        }
                    }
                }
                s
            })
            .collect();
        let (mut sign_changes, mut sum, mut sum_sq, mut max, mut at_infinity) =
            (0, 0.0, 0.0, 0.0f64, 0);
        for s in &sums {
            sign_changes += s.sign_changes;
            sum += s.sum;
            sum_sq += s.sum_sq;
            max = max.max(s.max);
            at_infinity += s.at_infinity;
        }
        let v = (m * n).max(1) as f64;
        let error = if at_infinity > 0 {
            ReprojectionError {
                mean: f64::INFINITY,
                rms: f64::INFINITY,
                max: f64::INFINITY,
                at_infinity,
            }
        } else {
            ReprojectionError {
                mean: sum / v,
                rms: (sum_sq / v).sqrt(),
                max,
                at_infinity,
            }
        };
        Ok(Reprojected {
            depths: DMatrix::from_vec(m, n, depths),
            sign_changes,
            error,
        })
    }
}

/// The common point count of views `x[i]` (0 without views). Errors (invalid input): a view
/// with another count, naming it.
pub(crate) fn complete_point_count<T>(x: &[Vec<T>]) -> Result<usize> {
    let n = x.first().map_or(0, Vec::len);
    match x.iter().position(|v| v.len() != n) {
        Some(i) => Err(MvgError::argument(
            "x",
            format!(
                "view {i} has {} points but view 0 has {n}: tracks must be complete",
                x[i].len()
            ),
        )),
        None => Ok(n),
    }
}

/// The smallest row (`rows = true`) or column norm of `l` over the mean of those norms, and
/// where it is (the first on ties); 0 when the mean is 0.
pub(crate) fn min_share(l: &DMatrix<f64>, rows: bool) -> (f64, usize) {
    let (m, n) = l.shape();
    let norms: Vec<f64> = if rows {
        let mut sq = vec![0.0; m];
        for col in l.as_slice().chunks_exact(m.max(1)) {
            sq.iter_mut().zip(col).for_each(|(a, v)| *a += v * v);
        }
        sq.iter().map(|v| v.sqrt()).collect()
    } else {
        l.as_slice()
            .chunks_exact(m.max(1))
            .take(n)
            .map(|c| c.iter().map(|v| v * v).sum::<f64>().sqrt())
            .collect()
    };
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
