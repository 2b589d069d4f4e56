//! The image points of a factorization, borrowed view by view, and the passes of each
//! iteration over them.
//!
//! Every iteration of the Sturm–Triggs method touches each of the `m n` observations a few
//! times: it builds `W = [λ_ip x_ip]`, reprojects
//! `λ'_ip = x_ipᵀ (P_i X_p) / ‖x_ip‖²`, counts sign changes and measures the image error. Those
//! passes run here on the caller's view-major points (no copy: the working set is what is
//! moved), with each view's rule for taking image distances to pixels (a scale factor for
//! the similarities of the standardizations, a mapping by `T⁻¹` otherwise). A pass works on
//! fixed blocks of points in parallel; within a block it goes group by group of views (16
//! for `W` and the triplet norms, 4 for the reprojection), reading each view's points of the
//! block as one short run and writing the group's rows of each point-major column. Partial
//! sums are added in a fixed order within and across blocks, so that every figure is
//! bit-identical for any number of threads.

use super::iterate::ReprojectionError;
use crate::error::{MvgError, Result};
use crate::geom::{Mat3, Mat34, Vec3, Vec4};
use crate::linalg::{count_where, sum_sq};
use crate::standardize::ImageTransform;
use multiversion::multiversion;
use nalgebra::DMatrix;
use rayon::prelude::*;

/// Points per block of a parallel pass (fixed, so that the summation order is too).
const POINT_BLOCK: usize = 256;

/// Views read together within a block of points: few enough streams for the prefetchers
/// whatever the number of views.
const VIEW_GROUP: usize = 16;

/// Whether the homogeneous point `y` is at infinity (`|w| ≤ 10⁻¹⁴ ‖y‖`, the test of
/// [`crate::geom::dehom`], here without the square root) or not finite.
#[inline(always)]
fn at_infinity(y: [f64; 3]) -> bool {
    let sq = y[0] * y[0] + y[1] * y[1] + y[2] * y[2];
    !(sq.is_finite() && y[2] * y[2] > 1e-28 * sq)
}

/// The first of a view's points `x = T x_px` that is at infinity or not finite where its
/// image error is measured (after `T⁻¹` when `T` is not a similarity), if any: the check of
/// [`Observations::new`], for a caller that has the view at hand in the cache.
pub(crate) fn first_at_infinity(view: &[Vec3], transform: &ImageTransform) -> Option<usize> {
    first_at_infinity_in(view, &ErrorFrame::of(transform))
}

/// [`first_at_infinity`] in the error frame `frame`.
fn first_at_infinity_in(view: &[Vec3], frame: &ErrorFrame) -> Option<usize> {
    let infinite = |xp: &Vec3| at_infinity(frame.map([xp.x, xp.y, xp.z]));
    // A branch-free pass first; the point is looked for only then.
    let any = count_where(view, infinite) > 0;
    any.then(|| view.iter().position(infinite)).flatten()
}

/// The error for observation `p` of view `i` at infinity (invalid input).
pub(crate) fn at_infinity_error(p: usize, i: usize) -> MvgError {
    MvgError::argument(
        "x",
        format!("point {p} of view {i} is at infinity or not finite"),
    )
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

    /// `y` (in `x`'s frame) in the error frame, homogeneous (unchanged for a similarity).
    #[inline(always)]
    fn map(&self, y: [f64; 3]) -> [f64; 3] {
        match self {
            ErrorFrame::Scaled(_) => y,
            ErrorFrame::Mapped(t) => {
                let v = t * Vec3::new(y[0], y[1], y[2]);
                [v.x, v.y, v.z]
            }
        }
    }

    #[inline(always)]
    fn scale(&self) -> f64 {
        match self {
            ErrorFrame::Scaled(k) => *k,
            ErrorFrame::Mapped(_) => 1.0,
        }
    }
}

/// The observations `x_ip` (standardized, homogeneous) of complete tracks, borrowed view by
/// view as the caller holds them.
#[derive(Debug, Clone)]
pub(crate) struct Observations<'a> {
    m: usize,
    n: usize,
    /// `views[i][p] = x_ip`.
    views: &'a [Vec<Vec3>],
    /// Per view, how its image errors reach the reported frame (pixels with transforms).
    frames: Vec<ErrorFrame>,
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
    /// The [`DepthShares`] of `depths`, as [`depth_shares`] gives them.
    pub shares: DepthShares,
}

/// What one pass forming the measurement matrix gives.
#[derive(Debug, Clone)]
pub(crate) struct Measurement {
    /// The depths of `W`, rescaled when it is balanced (`m × n`).
    pub depths: DMatrix<f64>,
    /// `W = [λ_ip x_ip]` (`3m × n`) for those depths.
    pub w: DMatrix<f64>,
    /// The [`DepthShares`] of `depths`, as [`depth_shares`] gives them, when asked for.
    pub shares: Option<DepthShares>,
}

/// Partial results of one block of points.
#[derive(Default)]
struct BlockSums {
    sign_changes: usize,
    sum: f64,
    sum_sq: f64,
    max: f64,
    at_infinity: usize,
    norms: BlockNorms,
}

impl<'a> Observations<'a> {
    /// Take `x[i][p]` (`m` views of the same `n` points). With `transforms` (`x = T_i x_px`,
    /// one per view) image errors are in pixels, otherwise in the frame of `x`.
    ///
    /// Errors: no views, a ragged `x`, a transform count that is not `m`, or an observation at
    /// infinity (invalid input).
    pub fn new(x: &'a [Vec<Vec3>], transforms: Option<&[ImageTransform]>) -> Result<Self> {
        Self::build(x, transforms, true)
    }

    /// [`Observations::new`], with the check for points at infinity when `check`.
    fn build(
        x: &'a [Vec<Vec3>],
        transforms: Option<&[ImageTransform]>,
        check: bool,
    ) -> Result<Self> {
        let m = x.len();
        if m == 0 {
            return Err(MvgError::argument("x", "no views"));
        }
        let n = complete_point_count(x)?;
        let frames: Vec<ErrorFrame> = match transforms {
            Some(t) if t.len() != m => {
                return Err(MvgError::argument(
                    "transforms",
                    format!("expected one per view ({m}), got {}", t.len()),
                ))
            }
            Some(t) => t.iter().map(ErrorFrame::of).collect(),
            None => vec![ErrorFrame::Scaled(1.0); m],
        };
        if check {
            // In parallel over the views, reading only: the first observation at infinity in
            // point-major order (smallest point, then smallest view) is reported.
            let bad = x
                .par_iter()
                .zip(&frames)
                .enumerate()
                .filter_map(|(i, (view, frame))| first_at_infinity_in(view, frame).map(|p| (p, i)))
                .min();
            if let Some((p, i)) = bad {
                return Err(at_infinity_error(p, i));
            }
        }
        Ok(Observations {
            m,
            n,
            views: x,
            frames,
        })
    }

    /// [`Observations::new`] for points the caller has already checked with
    /// [`first_at_infinity`] (view by view, against the same transforms), so that they are
    /// not read once more; the counts are still checked.
    pub fn with_checked_points(
        x: &'a [Vec<Vec3>],
        transforms: Option<&[ImageTransform]>,
    ) -> Result<Self> {
        Self::build(x, transforms, false)
    }

    /// Each view's points `p0 .. p0 + len` (a block of a parallel pass).
    fn block(&self, p0: usize, len: usize) -> Vec<&'a [Vec3]> {
        self.views.iter().map(|v| &v[p0..p0 + len]).collect()
    }

    /// With `scales = (r, c)`, the rescaled depths `λ'_ip = (r_i c_p) λ_ip` and
    /// `W = [λ'_ip x_ip]`, in one parallel pass over fixed blocks of points; without, `λ` and
    /// `W = [λ_ip x_ip]`. With `shares`, the shares of those depths come with them.
    pub fn balanced_measurement(
        &self,
        depths: &DMatrix<f64>,
        scales: Option<(&[f64], &[f64])>,
        shares: bool,
    ) -> Measurement {
        let m = self.m;
        let mut w = vec![0.0; 3 * m * self.n];
        let mut l = depths.as_slice().to_vec();
        let norms: Vec<Option<BlockNorms>> = w
            .par_chunks_mut(3 * m * POINT_BLOCK)
            .zip(l.par_chunks_mut(m * POINT_BLOCK))
            .enumerate()
            .map(|(b, (wb, lb))| {
                let (p0, len) = (b * POINT_BLOCK, lb.len() / m);
                if let Some((r, c)) = scales {
                    for (lc, cp) in lb.chunks_exact_mut(m).zip(&c[p0..p0 + len]) {
                        lc.iter_mut().zip(r).for_each(|(v, ri)| *v *= ri * cp);
                    }
                }
                let xb = self.block(p0, len);
                // Group by group of views, down the block's points: each group reads its
                // views' runs in order and writes its segment of every column of W.
                for g in (0..m).step_by(VIEW_GROUP) {
                    let views = &xb[g..m.min(g + VIEW_GROUP)];
                    for (q, (wc, lc)) in wb
                        .chunks_exact_mut(3 * m)
                        .zip(lb.chunks_exact(m))
                        .enumerate()
                    {
                        let (wg, lg) = (&mut wc[3 * g..], &lc[g..]);
                        for ((wt, xv), lam) in wg.chunks_exact_mut(3).zip(views).zip(lg) {
                            wt.iter_mut()
                                .zip(xv[q].iter())
                                .for_each(|(w, x)| *w = lam * x);
                        }
                    }
                }
                shares.then(|| BlockNorms::of(lb, m))
            })
            .collect();
        Measurement {
            depths: DMatrix::from_vec(m, self.n, l),
            w: DMatrix::from_vec(3 * m, self.n, w),
            shares: shares.then(|| shares_of_blocks(m, norms.iter().flatten())),
        }
    }

    /// `‖λ_ip x_ip‖²` (`m × n`): the squared norms of the row triplets of each column of
    /// `W = [λ_ip x_ip]`, without forming `W`; in parallel over fixed blocks of points.
    pub fn triplet_norms(&self, depths: &DMatrix<f64>) -> DMatrix<f64> {
        let m = self.m;
        let mut data = vec![0.0; m * self.n];
        data.par_chunks_mut(m * POINT_BLOCK)
            .zip(depths.as_slice().par_chunks(m * POINT_BLOCK))
            .enumerate()
            .for_each(|(b, (out, lb))| {
                let xb = self.block(b * POINT_BLOCK, lb.len() / m);
                // Group by group of views, as in `balanced_measurement`.
                for g in (0..m).step_by(VIEW_GROUP) {
                    let views = &xb[g..m.min(g + VIEW_GROUP)];
                    for (q, (oc, lc)) in out.chunks_exact_mut(m).zip(lb.chunks_exact(m)).enumerate()
                    {
                        for ((o, xv), l) in oc[g..].iter_mut().zip(views).zip(&lc[g..]) {
                            *o = l * l * xv[q].norm_squared();
                        }
                    }
                }
            });
        DMatrix::from_vec(m, self.n, data)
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
        // Row-major camera entries, read twelve at a time; and, when every view's error frame
        // is a similarity, in groups of views for the kernel that works on groups.
        let rows: Vec<[f64; 12]> = cameras
            .iter()
            .map(|p| std::array::from_fn(|k| p[(k / 4, k % 4)]))
            .collect();
        let scales: Option<Vec<f64>> = self
            .frames
            .iter()
            .map(|f| match f {
                ErrorFrame::Scaled(k) => Some(*k),
                ErrorFrame::Mapped(_) => None,
            })
            .collect();
        let groups = match scales {
            Some(_) => lane_cameras(&rows),
            None => Vec::new(),
        };
        let mut depths = vec![0.0; m * n];
        let sums: Vec<BlockSums> = depths
            .par_chunks_mut(m * POINT_BLOCK)
            .enumerate()
            .map(|(b, out)| {
                let p0 = b * POINT_BLOCK;
                let len = out.len() / m.max(1);
                let xb = self.block(p0, len);
                let reference = reference.map(|r| &r.as_slice()[m * p0..m * (p0 + len)]);
                let mut sums = match &scales {
                    Some(k) => reproject_block_similar(
                        &xb,
                        &points[p0..p0 + len],
                        &groups,
                        k,
                        reference,
                        out,
                    ),
                    None => reproject_block(
                        &xb,
                        &points[p0..p0 + len],
                        &rows,
                        &self.frames,
                        reference,
                        out,
                    ),
                };
                // While the block's depths are in the cache.
                sums.norms = BlockNorms::of(out, m);
                sums
            })
            .collect();
        let mut total = BlockSums::default();
        for s in &sums {
            total.sign_changes += s.sign_changes;
            total.sum += s.sum;
            total.sum_sq += s.sum_sq;
            total.max = total.max.max(s.max);
            total.at_infinity += s.at_infinity;
        }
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
        Ok(Reprojected {
            depths: DMatrix::from_vec(m, n, depths),
            sign_changes: total.sign_changes,
            error,
            shares: shares_of_blocks(m, sums.iter().map(|s| &s.norms)),
        })
    }
}

/// One block of points of [`Observations::reproject`]: `views[i]` holds view `i`'s points of
/// the block and `reference` the block's columns, `out` receives its depths (compiled for
/// AVX2 and FMA too, chosen at run time; the operations and their order are the same, so the
/// result does not depend on the instruction set).
#[multiversion(targets("x86_64+avx2+fma"))]
fn reproject_block(
    views: &[&[Vec3]],
    points: &[Vec4],
    cameras: &[[f64; 12]],
    frames: &[ErrorFrame],
    reference: Option<&[f64]>,
    out: &mut [f64],
) -> BlockSums {
    let m = cameras.len();
    let mut s = BlockSums::default();
    for (q, (col, xw)) in out.chunks_exact_mut(m).zip(points).enumerate() {
        for (i, (((d, c), frame), view)) in col
            .iter_mut()
            .zip(cameras)
            .zip(frames)
            .zip(views)
            .enumerate()
        {
            let y = [
                c[0] * xw.x + c[1] * xw.y + c[2] * xw.z + c[3] * xw.w,
                c[4] * xw.x + c[5] * xw.y + c[6] * xw.z + c[7] * xw.w,
                c[8] * xw.x + c[9] * xw.y + c[10] * xw.z + c[11] * xw.w,
            ];
            let o = [view[q].x, view[q].y, view[q].z];
            let (oo, oy) = (
                o[0] * o[0] + o[1] * o[1] + o[2] * o[2],
                o[0] * y[0] + o[1] * y[1] + o[2] * y[2],
            );
            let (a, b) = (frame.map(y), frame.map(o));
            // Observations at infinity are refused before any pass (by `Observations::new`, or
            // by the caller of `Observations::with_checked_points`).
            if at_infinity(a) || at_infinity(b) {
                *d = oy / oo;
                s.at_infinity += 1;
            } else {
                // One division for both: λ' = oᵀy / ‖o‖², and the distance between
                // (a₀, a₁)/a₂ and (b₀, b₁)/b₂, which is ‖(a₀b₂ − b₀a₂, a₁b₂ − b₁a₂)‖ / |a₂b₂|.
                let ab = a[2] * b[2];
                let r = 1.0 / (oo * ab);
                *d = oy * ab * r;
                let (du, dv) = (a[0] * b[2] - b[0] * a[2], a[1] * b[2] - b[1] * a[2]);
                let e = frame.scale() * (du * du + dv * dv).sqrt() * (oo * r).abs();
                s.sum += e;
                s.sum_sq += e * e;
                s.max = s.max.max(e);
            }
            if let Some(r) = reference {
                // Branch-free: `&` rather than `&&`.
                let was = r[q * m + i];
                let kept = (d.signum() == was.signum()) & (*d != 0.0) & (was != 0.0);
                s.sign_changes += usize::from(!kept);
            }
        }
    }
    s
}

/// Views per group of [`reproject_block_similar`].
const LANES: usize = 4;

/// The cameras of [`LANES`] consecutive views, entry by entry: `c[k][l]` is entry `k`
/// (row-major) of the group's view `l`; views past the last are zero.
type LaneCameras = [[f64; LANES]; 12];

/// The camera groups of [`reproject_block_similar`] from the row-major cameras.
fn lane_cameras(rows: &[[f64; 12]]) -> Vec<LaneCameras> {
    rows.chunks(LANES)
        .map(|g| std::array::from_fn(|k| std::array::from_fn(|l| g.get(l).map_or(0.0, |r| r[k]))))
        .collect()
}

/// Per-lane partial results of [`reproject_block_similar`].
#[derive(Default)]
struct LaneSums {
    sum: [f64; LANES],
    sum_sq: [f64; LANES],
    max: [f64; LANES],
    infinite: usize,
    changed: usize,
}

impl LaneSums {
    /// Add the first `width` lanes of a group: its errors `e` and lanes at infinity.
    #[inline(always)]
    fn add(&mut self, e: &[f64; LANES], bad: &[bool; LANES], width: usize) {
        for l in 0..width {
            self.sum[l] += e[l];
            self.sum_sq[l] += e[l] * e[l];
            self.max[l] = self.max[l].max(e[l]);
            self.infinite += usize::from(bad[l]);
        }
    }

    /// Count the first `width` lanes whose depth `d` does not keep the sign of `was` (a zero
    /// on either side counts as a change); branch-free.
    #[inline(always)]
    fn count_changes(&mut self, d: &[f64; LANES], was: &[f64; LANES], width: usize) {
        for l in 0..width {
            let kept = (d[l].signum() == was[l].signum()) & (d[l] != 0.0) & (was[l] != 0.0);
            self.changed += usize::from(!kept);
        }
    }
}

/// [`reproject_block`] when every view's error frame is a similarity (Hartley's and Triggs'
/// standardizations, or none): the same depths, bit for bit, computed branch-free on fixed
/// groups of [`LANES`] views so that the lanes run as vector operations. `cameras` holds
/// the groups ([`lane_cameras`]), `scales` the views' pixel factors. The error sums are kept
/// per lane and added in lane order, a fixed order (compiled for AVX2 and FMA too, chosen at
/// run time, with the same operations).
#[multiversion(targets("x86_64+avx2+fma"))]
fn reproject_block_similar(
    views: &[&[Vec3]],
    points: &[Vec4],
    cameras: &[LaneCameras],
    scales: &[f64],
    reference: Option<&[f64]>,
    out: &mut [f64],
) -> BlockSums {
    let (m, len) = (scales.len(), points.len());
    let mut acc = LaneSums::default();
    // Group by group, down the block's points: each group reads its views' runs in order.
    for (g, c) in cameras.iter().enumerate() {
        let start = g * LANES;
        let width = LANES.min(m - start);
        let mut k = [0.0; LANES];
        k[..width].copy_from_slice(&scales[start..start + width]);
        // Lanes past the last view read the group's first view; their results are dropped.
        let vs: [&[Vec3]; LANES] =
            std::array::from_fn(|l| &views[start + if l < width { l } else { 0 }][..len]);
        for (q, xw) in points.iter().enumerate() {
            let x = [xw.x, xw.y, xw.z, xw.w];
            // The group's observations, coordinate by coordinate; `(0, 0, 1)` past the last.
            let mut o = [[0.0; LANES], [0.0; LANES], [1.0; LANES]];
            for l in 0..LANES {
                let (v, live) = (&vs[l][q], l < width);
                o[0][l] = if live { v.x } else { 0.0 };
                o[1][l] = if live { v.y } else { 0.0 };
                o[2][l] = if live { v.z } else { 1.0 };
            }
            let mut d = [0.0; LANES];
            let mut e = [0.0; LANES];
            let mut bad = [false; LANES];
            let (mut dot_oy, mut sq_o) = ([0.0; LANES], [0.0; LANES]);
            for l in 0..LANES {
                let y = [
                    c[0][l] * x[0] + c[1][l] * x[1] + c[2][l] * x[2] + c[3][l] * x[3],
                    c[4][l] * x[0] + c[5][l] * x[1] + c[6][l] * x[2] + c[7][l] * x[3],
                    c[8][l] * x[0] + c[9][l] * x[1] + c[10][l] * x[2] + c[11][l] * x[3],
                ];
                let ol = [o[0][l], o[1][l], o[2][l]];
                let (oo, oy) = (
                    ol[0] * ol[0] + ol[1] * ol[1] + ol[2] * ol[2],
                    ol[0] * y[0] + ol[1] * y[1] + ol[2] * y[2],
                );
                let ab = y[2] * ol[2];
                let r = 1.0 / (oo * ab);
                let (du, dv) = (y[0] * ol[2] - ol[0] * y[2], y[1] * ol[2] - ol[1] * y[2]);
                let err = k[l] * (du * du + dv * dv).sqrt() * (oo * r).abs();
                let inf = at_infinity(y) | at_infinity(ol);
                // Selects, not branches, across the lanes.
                d[l] = oy * ab * r;
                e[l] = if inf { 0.0 } else { err };
                bad[l] = inf;
                (dot_oy[l], sq_o[l]) = (oy, oo);
            }
            // Points at infinity are rare: their depths `oᵀy / ‖o‖²` take a second division
            // only in a group that has one (lanes past the last view are at infinity and
            // dropped, so they do not count).
            if bad[..width].contains(&true) {
                for l in 0..width {
                    if bad[l] {
                        d[l] = dot_oy[l] / sq_o[l];
                    }
                }
            }
            let at = q * m + start;
            if width == LANES {
                out[at..at + LANES].copy_from_slice(&d);
                acc.add(&e, &bad, LANES);
                if let Some(r) = reference {
                    let was: &[f64; LANES] = r[at..at + LANES].try_into().expect("a full group");
                    acc.count_changes(&d, was, LANES);
                }
            } else {
                out[at..at + width].copy_from_slice(&d[..width]);
                acc.add(&e, &bad, width);
                if let Some(r) = reference {
                    let mut was = [0.0; LANES];
                    was[..width].copy_from_slice(&r[at..at + width]);
                    acc.count_changes(&d, &was, width);
                }
            }
        }
    }
    let LaneSums {
        sum,
        sum_sq,
        max,
        infinite,
        changed,
    } = acc;
    BlockSums {
        sign_changes: changed,
        sum: (sum[0] + sum[1]) + (sum[2] + sum[3]),
        sum_sq: (sum_sq[0] + sum_sq[1]) + (sum_sq[2] + sum_sq[3]),
        max: max[0].max(max[1]).max(max[2].max(max[3])),
        at_infinity: infinite,
        norms: BlockNorms::default(),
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

/// The smallest share of a view (row) and of a point (column) of a depth matrix: each one's
/// norm over the mean of those norms, with where it is (the first on ties; 0 when the mean is
/// 0), as `((view share, view), (point share, point))`.
pub(crate) type DepthShares = ((f64, usize), (f64, usize));

/// What the depth shares are made of, for one block of points: each view's sum of squares
/// over the block, and each point's norm (its sum of squares in four partial sums, like
/// [`crate::linalg::dot`]).
#[derive(Debug, Default)]
struct BlockNorms {
    row_sq: Vec<f64>,
    cols: Vec<f64>,
}

impl BlockNorms {
    /// The norms of the block `l` (column-major, `m` rows).
    fn of(l: &[f64], m: usize) -> Self {
        let mut norms = BlockNorms {
            row_sq: vec![0.0; m],
            cols: Vec::with_capacity(l.len() / m.max(1)),
        };
        for c in l.chunks_exact(m.max(1)) {
            norms
                .row_sq
                .iter_mut()
                .zip(c)
                .for_each(|(a, v)| *a += v * v);
            norms.cols.push(sum_sq(c).sqrt());
        }
        norms
    }
}

/// The shares from the norms of consecutive blocks of points: the views' sums of squares
/// added in block order, the points' norms in turn.
fn shares_of_blocks<'b>(m: usize, blocks: impl IntoIterator<Item = &'b BlockNorms>) -> DepthShares {
    let mut row_sq = vec![0.0; m];
    let mut cols = Vec::new();
    for b in blocks {
        row_sq.iter_mut().zip(&b.row_sq).for_each(|(a, v)| *a += v);
        cols.extend_from_slice(&b.cols);
    }
    let rows: Vec<f64> = row_sq.iter().map(|v| v.sqrt()).collect();
    (smallest_share(&rows), smallest_share(&cols))
}

/// The [`DepthShares`] of the depths `l` (`m × n`), in parallel over fixed blocks of
/// [`POINT_BLOCK`] points whose sums are added in block order (the order
/// [`Observations::reproject`] uses for the same figures, so both agree bit for bit).
pub(crate) fn depth_shares(l: &DMatrix<f64>) -> DepthShares {
    let m = l.nrows();
    let blocks: Vec<BlockNorms> = l
        .as_slice()
        .par_chunks((m * POINT_BLOCK).max(1))
        .map(|b| BlockNorms::of(b, m))
        .collect();
    shares_of_blocks(m, &blocks)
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
    /// named (smallest point, then smallest view); no views at all is refused.
    #[test]
    fn first_observation_at_infinity_is_named_in_point_major_order() {
        let mut x = vec![vec![Vec3::new(0.1, 0.2, 1.0); 400]; 6];
        x[0][300].z = 0.0;
        x[5][10].z = 0.0;
        x[2][10] = Vec3::new(f64::NAN, 0.0, 1.0);
        let e = Observations::new(&x, None).unwrap_err().to_string();
        assert!(e.contains("point 10 of view 2"), "{e}");
        assert!(Observations::new(&[], None).is_err());
        assert!(crate::factorize::reprojection_error(&[], &[], &[], None).is_err());
    }

    /// Over several blocks of points and a view count off the group size, the reprojected
    /// depths and the mean image error are the direct formulas, for similarity frames (the
    /// grouped kernel) and with a general affine frame (the general kernel).
    #[test]
    fn reprojection_over_several_blocks_is_the_direct_formula() {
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
            let r = Observations::new(&x, Some(&transforms))
                .unwrap()
                .reproject(&cams, &pts, None)
                .unwrap();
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
                    let dist = (a.xy() / a.z - b.xy() / b.z).norm();
                    sum += dist;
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
    /// the smallest and where it is, over several blocks of points; the reprojection gives
    /// the shares of its depths bit for bit as `depth_shares` does.
    #[test]
    fn depth_shares_are_the_smallest_norms_over_their_mean() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        for (m, n) in [(2usize, 6usize), (5, 257), (9, 700)] {
            let mut l = DMatrix::from_fn(m, n, |_, _| rng.random_range(0.5..2.0));
            // A weak view and a weak point, away from the first of each.
            l.row_mut(m - 1).scale_mut(0.01);
            l.column_mut(n / 2 + 1).scale_mut(0.02);
            let rows: Vec<f64> = (0..m).map(|i| l.row(i).norm()).collect();
            let cols: Vec<f64> = (0..n).map(|p| l.column(p).norm()).collect();
            let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
            let ((vs, va), (ps, pa)) = depth_shares(&l);
            assert_eq!((va, pa), (m - 1, n / 2 + 1), "{m} × {n}");
            assert!((vs - rows[m - 1] / mean(&rows)).abs() <= 1e-14, "{vs}");
            assert!((ps - cols[n / 2 + 1] / mean(&cols)).abs() <= 1e-14, "{ps}");
        }
        assert_eq!(depth_shares(&DMatrix::zeros(3, 0)), ((0.0, 0), (0.0, 0)));

        let (m, n) = (6usize, 600usize);
        let x = random_views(&mut rng, m, n);
        let cams: Vec<Mat34> = (0..m)
            .map(|_| Mat34::from_fn(|_, _| rng.random_range(-1.0..1.0)))
            .collect();
        let pts: Vec<Vec4> = (0..n)
            .map(|_| Vec4::from_fn(|_, _| rng.random_range(-1.0..1.0)))
            .collect();
        let r = Observations::new(&x, None)
            .unwrap()
            .reproject(&cams, &pts, None)
            .unwrap();
        assert_eq!(r.shares, depth_shares(&r.depths));
    }

    /// `W`, the rescaled depths and the triplet norms are the entrywise formulas bit for bit,
    /// for view counts below, at and past the view group and point counts past one block.
    #[test]
    fn measurement_and_triplet_norms_are_the_entrywise_formulas() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for (m, n) in [(3usize, 7usize), (16, 300), (17, 300), (40, 513)] {
            let x: Vec<Vec<Vec3>> = (0..m)
                .map(|_| {
                    (0..n)
                        .map(|_| Vec3::from_fn(|_, _| rng.random_range(0.5..1.5)))
                        .collect()
                })
                .collect();
            let depths = DMatrix::from_fn(m, n, |_, _| rng.random_range(-2.0..2.0));
            let r: Vec<f64> = (0..m).map(|_| rng.random_range(0.5..2.0)).collect();
            let c: Vec<f64> = (0..n).map(|_| rng.random_range(0.5..2.0)).collect();
            let obs = Observations::new(&x, None).unwrap();
            let Measurement {
                depths: l,
                w,
                shares,
            } = obs.balanced_measurement(&depths, Some((&r, &c)), true);
            assert_eq!(shares, Some(depth_shares(&l)), "m = {m}");
            assert_eq!(obs.balanced_measurement(&depths, None, false).shares, None);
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

    /// The kernel on groups of views gives the general kernel's depths bit for bit, and its
    /// sums to rounding, for view counts on and off the group size, with reprojections at
    /// infinity and sign changes against a reference.
    #[test]
    fn grouped_kernel_is_the_general_kernel() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for m in [1usize, 3, 4, 7, 50] {
            let n = 37;
            let mut rows: Vec<[f64; 12]> = (0..m)
                .map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0)))
                .collect();
            // A camera whose third row is zero: every point reprojects to infinity there.
            if m > 2 {
                rows[2][8..].iter_mut().for_each(|v| *v = 0.0);
            }
            let points: Vec<Vec4> = (0..n)
                .map(|_| Vec4::from_fn(|_, _| rng.random_range(-1.0..1.0)))
                .collect();
            let x = random_views(&mut rng, m, n);
            let views: Vec<&[Vec3]> = x.iter().map(Vec::as_slice).collect();
            let reference: Vec<f64> = (0..m * n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let scales: Vec<f64> = (0..m).map(|_| rng.random_range(0.5..200.0)).collect();
            let frames: Vec<ErrorFrame> = scales.iter().map(|k| ErrorFrame::Scaled(*k)).collect();
            let (mut a, mut b) = (vec![0.0; m * n], vec![0.0; m * n]);
            let general =
                reproject_block(&views, &points, &rows, &frames, Some(&reference), &mut a);
            let grouped = reproject_block_similar(
                &views,
                &points,
                &lane_cameras(&rows),
                &scales,
                Some(&reference),
                &mut b,
            );
            let bits = |v: &[f64]| v.iter().map(|d| d.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a), bits(&b), "m = {m}");
            assert_eq!(
                (general.sign_changes, general.at_infinity, general.max),
                (grouped.sign_changes, grouped.at_infinity, grouped.max),
                "m = {m}"
            );
            assert!(general.sign_changes > 0);
            assert_eq!(general.at_infinity, if m > 2 { n } else { 0 });
            for (x, y) in [(general.sum, grouped.sum), (general.sum_sq, grouped.sum_sq)] {
                assert!((x - y).abs() <= 1e-12 * x.abs(), "m = {m}: {x} vs {y}");
            }
        }
    }
}
