//! Pairwise fundamental matrices and epipoles for the depth chain.
//!
//! For each view pair `(parent i, child j)` the fundamental matrix `F_ji` (`x_jᵀ F_ji x_i = 0`,
//! CONVENTIONS.md) is estimated from the pixel correspondences by a pluggable
//! [`PairFundamental`] — by default the normalized 8-point algorithm, as in the papers — and
//! then expressed in the factorization's standardized frames `x' = T x` (one similarity `T_i`
//! per image, [`ImageTransform`]):
//!
//! ```text
//!   x'_jᵀ F' x'_i = x_jᵀ F x_i   for   F' = T_j⁻ᵀ F T_i⁻¹,      e' = T_j e,
//! ```
//!
//! so `F'` maps standardized points to standardized lines exactly as `F` maps pixel points to
//! pixel lines (`F' x'_i = T_j⁻ᵀ (F x_i)`, the line rule of [`ImageTransform::apply_line`]).
//! `F'` is scaled to unit Frobenius norm and its epipole `e_i^j` is taken as its unit left null
//! vector (`e'ᵀ F' = eᵀ F T_i⁻¹ = 0`); both scales are arbitrary, which a tree of links
//! absorbs (see [`super::depths`]) and a redundant set must make consistent first (see
//! [`super::joint`]).
//!
//! The pairs are estimated in parallel; the results are collected in the order of the pairs
//! and do not depend on the number of threads (the robust estimator uses the same seed for
//! every pair and is itself deterministic).

use super::depths::{left_null_vector, DepthLink};
use crate::error::{MvgError, Result};
use crate::estimate::fundamental::view_moments::{fundamental_8point_tabulated, ViewMoments};
use crate::estimate::robust::{RobustFundamentalOptions, RobustOptions};
use crate::estimate::{estimate_fundamental, FundamentalMethod, RobustEstimation};
use crate::geom::{Mat3, Vec2, Vec3};
use crate::standardize::{hartley_of, ImageTransform};
use multiversion::multiversion;
use rayon::prelude::*;

/// Fewest correspondences a pair needs (the 8-point algorithm).
pub const MIN_PAIR_POINTS: usize = 8;

/// The built-in estimators of a pair's fundamental matrix (all through
/// [`crate::estimate::estimate_fundamental`], in pixels).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PairEstimator {
    /// The normalized linear 8-point algorithm with rank-2 projection (the papers' choice).
    #[default]
    EightPoint,
    /// The statistically optimal (gold-standard or Sampson) fit, started from the 8-point one.
    Optimal,
    /// LO-MSAC with degeneracy tests, then the robust M-estimator: for data with outliers.
    Robust,
}

impl PairEstimator {
    /// The estimator's name, as the factorization options spell it: `"8point"`, `"optimal"`,
    /// `"robust"` (those of the corresponding [`FundamentalMethod`]).
    pub fn method(&self) -> &'static str {
        match self {
            PairEstimator::EightPoint => "8point",
            PairEstimator::Optimal => "optimal",
            PairEstimator::Robust => "robust",
        }
    }

    /// The [`FundamentalMethod`] of this estimator, with default options and the robust
    /// search seeded by `seed`.
    pub fn fundamental_method(&self, seed: u64) -> FundamentalMethod {
        match self {
            PairEstimator::EightPoint => FundamentalMethod::EightPoint,
            PairEstimator::Optimal => FundamentalMethod::Optimal(Default::default()),
            PairEstimator::Robust => FundamentalMethod::Robust(RobustEstimation {
                search: RobustFundamentalOptions {
                    search: RobustOptions {
                        seed,
                        ..RobustOptions::default()
                    },
                    ..RobustFundamentalOptions::default()
                },
                ..RobustEstimation::default()
            }),
        }
    }

    /// The estimator named by [`PairEstimator::method`]'s names (`None` for others).
    pub fn parse(name: &str) -> Option<Self> {
        match name {
            "8point" => Some(PairEstimator::EightPoint),
            "optimal" => Some(PairEstimator::Optimal),
            "robust" => Some(PairEstimator::Robust),
            _ => None,
        }
    }
}

/// A fundamental matrix fitted to one pair's correspondences, in pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct PairFit {
    /// `F_ji` in pixels: `x_jᵀ F x_i = 0` (any scale).
    pub f: Mat3,
    /// Which correspondences the fit kept (robust estimators); `None` means all.
    pub inliers: Option<Vec<bool>>,
    /// `√(mean d²)` of the Sampson distances `d` (px) over the kept correspondences.
    pub rms_px: f64,
}

impl PairFit {
    /// A fit that keeps every correspondence, with its Sampson RMS (px) computed here.
    pub fn from_fundamental(f: Mat3, xi: &[Vec2], xj: &[Vec2]) -> Self {
        let rms_px = (sampson_sum(&f, xi, xj) / xi.len().max(1) as f64).sqrt();
        PairFit {
            f,
            inliers: None,
            rms_px,
        }
    }

    /// The number of kept correspondences out of `n`.
    pub fn inlier_count(&self, n: usize) -> usize {
        self.inliers
            .as_ref()
            .map_or(n, |m| m.iter().filter(|b| **b).count())
    }
}

/// `Σ_k` of [`sampson_fundamental_sq`](crate::estimate::residuals::sampson_fundamental_sq)
/// over the correspondences, in one pass with the entries of `F` held in registers and four
/// partial sums in a fixed order (compiled for AVX2 and FMA too; the same operations either
/// way).
#[multiversion(targets("x86_64+avx2+fma"))]
fn sampson_sum(f: &Mat3, xi: &[Vec2], xj: &[Vec2]) -> f64 {
    let g: [f64; 9] = std::array::from_fn(|k| f[(k / 3, k % 3)]);
    let term = |a: &Vec2, b: &Vec2| {
        // l_j = F (a, 1), l_i = Fᵀ (b, 1), r = (b, 1)ᵀ F (a, 1).
        let lj = [
            g[0] * a.x + g[1] * a.y + g[2],
            g[3] * a.x + g[4] * a.y + g[5],
            g[6] * a.x + g[7] * a.y + g[8],
        ];
        let li = [
            g[0] * b.x + g[3] * b.y + g[6],
            g[1] * b.x + g[4] * b.y + g[7],
        ];
        let r = b.x * lj[0] + b.y * lj[1] + lj[2];
        let d = lj[0] * lj[0] + lj[1] * lj[1] + li[0] * li[0] + li[1] * li[1];
        let r2 = r * r;
        // Selects rather than branches (the lanes below vectorize).
        let zero_or_inf = if r2 == 0.0 { 0.0 } else { f64::INFINITY };
        if d > 0.0 {
            r2 / d
        } else {
            zero_or_inf
        }
    };
    // Correspondence k goes to partial sum k mod 4, four at a time.
    let mut acc = [0.0; 4];
    let (qi, qj) = (xi.chunks_exact(4), xj.chunks_exact(4));
    let (ti, tj) = (qi.remainder(), qj.remainder());
    for (a, b) in qi.zip(qj) {
        for (l, s) in acc.iter_mut().enumerate() {
            *s += term(&a[l], &b[l]);
        }
    }
    for (l, (a, b)) in ti.iter().zip(tj).enumerate() {
        acc[l] += term(a, b);
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// A way of estimating a pair's fundamental matrix `F_ji` (`x_jᵀ F x_i = 0`) from pixel
/// correspondences `xi[p] ↔ xj[p]`.
///
/// Implement [`PairFundamental::fundamental`]; override [`PairFundamental::fit`] to report an
/// inlier mask or a residual of one's own. Closures
/// `Fn(&[Vec2], &[Vec2]) -> Result<Mat3> + Sync` implement it, as do [`PairEstimator`]
/// (default options) and [`PairEstimation`] (given options). `Sync`, because the pairs are
/// estimated in parallel.
pub trait PairFundamental: Sync {
    /// `F_ji` in pixels, any scale.
    fn fundamental(&self, xi: &[Vec2], xj: &[Vec2]) -> Result<Mat3>;

    /// `F_ji` with the correspondences it kept and its residual; by default all of them and
    /// the Sampson RMS of [`PairFundamental::fundamental`]'s matrix.
    fn fit(&self, xi: &[Vec2], xj: &[Vec2]) -> Result<PairFit> {
        let f = self.fundamental(xi, xj)?;
        Ok(PairFit::from_fundamental(f, xi, xj))
    }

    /// The built-in estimator this is, if any (`None` by default). For the 8-point algorithm
    /// [`try_estimate_links`] then standardizes each image once for all its pairs instead of
    /// once per pair (the same fit, to rounding).
    fn builtin(&self) -> Option<PairEstimator> {
        None
    }
}

impl<F> PairFundamental for F
where
    F: Fn(&[Vec2], &[Vec2]) -> Result<Mat3> + Sync,
{
    fn fundamental(&self, xi: &[Vec2], xj: &[Vec2]) -> Result<Mat3> {
        self(xi, xj)
    }
}

/// A built-in estimator with its options: the noise σ of the correspondences (px, which sets
/// the robust threshold and the optimal fit's weights) and the method with its options (the
/// robust seed among them).
#[derive(Debug, Clone, PartialEq)]
pub struct PairEstimation {
    /// Which estimator.
    pub estimator: PairEstimator,
    /// The noise σ (px per coordinate; default 1).
    pub sigma_px: f64,
    /// The estimator's method and options (default: [`PairEstimator::fundamental_method`]
    /// with seed 0).
    pub method: FundamentalMethod,
}

impl Default for PairEstimation {
    fn default() -> Self {
        PairEstimation::new(PairEstimator::default(), 1.0, 0)
    }
}

impl PairEstimation {
    /// `estimator` with noise `sigma_px` and robust seed `seed`, other options at their
    /// defaults.
    pub fn new(estimator: PairEstimator, sigma_px: f64, seed: u64) -> Self {
        PairEstimation {
            estimator,
            sigma_px,
            method: estimator.fundamental_method(seed),
        }
    }
}

impl PairFundamental for PairEstimation {
    fn fundamental(&self, xi: &[Vec2], xj: &[Vec2]) -> Result<Mat3> {
        Ok(self.fit(xi, xj)?.f)
    }

    fn fit(&self, xi: &[Vec2], xj: &[Vec2]) -> Result<PairFit> {
        let est = estimate_fundamental(xi, xj, self.sigma_px, &self.method)?;
        Ok(PairFit {
            f: est.model,
            inliers: est.info.fit.inliers,
            rms_px: est.info.fit.rms_px,
        })
    }

    fn builtin(&self) -> Option<PairEstimator> {
        Some(self.estimator)
    }
}

impl PairFundamental for PairEstimator {
    fn fundamental(&self, xi: &[Vec2], xj: &[Vec2]) -> Result<Mat3> {
        Ok(self.fit(xi, xj)?.f)
    }

    fn fit(&self, xi: &[Vec2], xj: &[Vec2]) -> Result<PairFit> {
        PairEstimation::new(*self, 1.0, 0).fit(xi, xj)
    }

    fn builtin(&self) -> Option<PairEstimator> {
        Some(*self)
    }
}

/// One estimated link: the standardized [`DepthLink`] and the pixel fit it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatedLink {
    /// `F' = T_child⁻ᵀ F T_parent⁻¹` (unit Frobenius norm) and its unit left null vector.
    pub link: DepthLink,
    /// The fit in pixels.
    pub fit: PairFit,
}

/// `F' = T_child⁻ᵀ F T_parent⁻¹`: a pixel fundamental matrix `F_{child,parent}` in the
/// standardized frames `x' = T x`, so that `x'_childᵀ F' x'_parent = x_childᵀ F x_parent`
/// (no rescaling).
pub fn fundamental_to_standardized(
    f: &Mat3,
    parent: &ImageTransform,
    child: &ImageTransform,
) -> Mat3 {
    child.t_inv.transpose() * f * parent.t_inv
}

/// The standardized homogeneous points `x'_ip = T_i (u, v, 1)ᵀ` of every view (third
/// coordinate 1, since each `T_i` is a similarity): the points the depths of this module
/// refer to, `λ_ip x'_ip = T_i P_i X_p`.
pub fn standardized_points(pixels: &[Vec<Vec2>], transforms: &[ImageTransform]) -> Vec<Vec<Vec3>> {
    pixels
        .par_iter()
        .zip(transforms)
        .map(|(view, t)| standardized_view(view, t))
        .collect()
}

/// One view of [`standardized_points`]: `T (u, v, 1)ᵀ` for each pixel `(u, v)` of `view`.
pub(crate) fn standardized_view(view: &[Vec2], t: &ImageTransform) -> Vec<Vec3> {
    view.iter()
        .map(|p| t.apply(&Vec3::new(p.x, p.y, 1.0)))
        .collect()
}

/// Checks the views (at least 2, the same number `n ≥ 8` of finite points each) and their
/// transforms (one each, finite and invertible); returns `(m, n)`.
pub(crate) fn check_views(
    pixels: &[Vec<Vec2>],
    transforms: &[ImageTransform],
) -> Result<(usize, usize)> {
    let m = pixels.len();
    if m < 2 {
        return Err(MvgError::argument(
            "pixels",
            format!("depth recovery needs at least 2 views, got {m}"),
        ));
    }
    let n = pixels[0].len();
    if let Some(i) = pixels.iter().position(|v| v.len() != n) {
        return Err(MvgError::argument(
            "pixels",
            format!(
                "every view needs the same points (complete tracks): view 0 has {n}, view {i} has {}",
                pixels[i].len()
            ),
        ));
    }
    if n < MIN_PAIR_POINTS {
        return Err(MvgError::argument(
            "pixels",
            format!("a fundamental matrix needs at least {MIN_PAIR_POINTS} points, got {n}"),
        ));
    }
    for (i, view) in pixels.iter().enumerate() {
        if let Some(p) = view
            .iter()
            .position(|q| !(q.x.is_finite() && q.y.is_finite()))
        {
            return Err(MvgError::argument(
                "pixels",
                format!("point {p} of view {i} is not finite"),
            ));
        }
    }
    if transforms.len() != m {
        return Err(MvgError::argument(
            "transforms",
            format!("expected one per view ({m}), got {}", transforms.len()),
        ));
    }
    for (i, t) in transforms.iter().enumerate() {
        let finite = t.t.iter().chain(t.t_inv.iter()).all(|v| v.is_finite());
        if !finite || (t.t * t.t_inv - Mat3::identity()).norm() > 1e-8 {
            return Err(MvgError::argument(
                "transforms",
                format!("the transform of view {i} is not finite or its inverse is wrong"),
            ));
        }
    }
    Ok((m, n))
}

/// Checks `(parent, child)` pairs against `m` views.
pub(crate) fn check_pairs(pairs: &[(usize, usize)], m: usize) -> Result<()> {
    for (k, &(i, j)) in pairs.iter().enumerate() {
        if i >= m || j >= m || i == j {
            return Err(MvgError::argument(
                "pairs",
                format!("pair {k} ({i}, {j}) needs two different views below {m}"),
            ));
        }
    }
    Ok(())
}

/// `err` with the view pair it concerns named in its message.
pub(crate) fn in_pair(err: MvgError, parent: usize, child: usize) -> MvgError {
    let tag = format!("view pair ({parent} → {child})");
    match err {
        MvgError::InvalidInput { location, reason } => MvgError::InvalidInput {
            location,
            reason: format!("{tag}: {reason}"),
        },
        MvgError::Degenerate { what, fix } => MvgError::Degenerate {
            what: format!("{tag}: {what}"),
            fix,
        },
        MvgError::NotConverged { iterations, reason } => MvgError::NotConverged {
            iterations,
            reason: format!("{tag}: {reason}"),
        },
        other => other,
    }
}

/// One pair: fit in pixels, move to the standardized frames, take the epipole.
fn estimate_one(
    pixels: &[Vec<Vec2>],
    transforms: &[ImageTransform],
    (i, j): (usize, usize),
    estimator: &dyn PairFundamental,
) -> Result<EstimatedLink> {
    let fit = estimator.fit(&pixels[i], &pixels[j])?;
    link_of_fit(fit, pixels, transforms, (i, j))
}

/// A pair's fit in pixels moved to the standardized frames, with its epipole.
fn link_of_fit(
    fit: PairFit,
    pixels: &[Vec<Vec2>],
    transforms: &[ImageTransform],
    (i, j): (usize, usize),
) -> Result<EstimatedLink> {
    if let Some(mask) = &fit.inliers {
        if mask.len() != pixels[i].len() {
            return Err(MvgError::argument(
                "estimator",
                format!(
                    "its inlier mask has {} entries for {} points",
                    mask.len(),
                    pixels[i].len()
                ),
            ));
        }
    }
    let fs = fundamental_to_standardized(&fit.f, &transforms[i], &transforms[j]);
    let norm = fs.norm();
    if !(norm.is_finite() && norm > 0.0) {
        return Err(MvgError::degenerate(
            "the estimated fundamental matrix is zero or not finite",
            "add correspondences spread over both images",
        ));
    }
    let f = fs / norm;
    let epipole = left_null_vector(&f)?;
    Ok(EstimatedLink {
        link: DepthLink {
            parent: i,
            child: j,
            f,
            epipole,
        },
        fit,
    })
}

/// Every pair's link or its own error (naming the pair), in the order of `pairs`.
///
/// `pixels[i][p]` is point `p` in view `i` (pixels, complete tracks), `transforms[i]` the
/// standardization `T_i` of view `i`, and each `(parent, child)` of `pairs` gives
/// `F_{child,parent}` (estimated from `pixels[parent] ↔ pixels[child]`) in the standardized
/// frames with its epipole `e_parent^child`. The outer error is for unusable input (ragged or
/// non-finite points, fewer than 8 points, a transform per view missing, a pair out of range
/// or of a view with itself).
pub fn try_estimate_links(
    pixels: &[Vec<Vec2>],
    transforms: &[ImageTransform],
    pairs: &[(usize, usize)],
    estimator: &dyn PairFundamental,
) -> Result<Vec<Result<EstimatedLink>>> {
    check_views(pixels, transforms)?;
    estimate_checked_links(pixels, transforms, pairs, estimator, PairNeeds::default())
}

/// What a caller of the pair estimation needs and knows, for the 8-point path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct PairNeeds {
    /// Measure each fit's Sampson RMS ([`PairFit::rms_px`]); NaN otherwise.
    pub residuals: bool,
    /// `transforms[i]` is Hartley's standardization of `pixels[i]` (the 8-point's own frame),
    /// so the fits use it instead of computing it again.
    pub hartley_frames: bool,
}

impl Default for PairNeeds {
    /// Residuals measured; frames not known to be Hartley's.
    fn default() -> Self {
        PairNeeds {
            residuals: true,
            hartley_frames: false,
        }
    }
}

/// [`try_estimate_links`] for views that passed [`check_views`], the 8-point fits as `needs`
/// says.
pub(crate) fn estimate_checked_links(
    pixels: &[Vec<Vec2>],
    transforms: &[ImageTransform],
    pairs: &[(usize, usize)],
    estimator: &dyn PairFundamental,
    needs: PairNeeds,
) -> Result<Vec<Result<EstimatedLink>>> {
    let m = pixels.len();
    check_pairs(pairs, m)?;
    if estimator.builtin() == Some(PairEstimator::EightPoint) {
        return Ok(eight_point_links(pixels, transforms, pairs, m, needs));
    }
    Ok(pairs
        .par_iter()
        .map(|&(i, j)| {
            estimate_one(pixels, transforms, (i, j), estimator).map_err(|e| in_pair(e, i, j))
        })
        .collect())
}

/// The tables of the views of the last pair or two a task fitted, and spare buffers: in a
/// chain consecutive pairs share a view (`(i−1, i)` then `(i, i+1)`, or the key view of
/// every pair), whose table is then made once per task, not once per pair. A table depends
/// on its view alone, so which task made it never changes a fit.
#[derive(Default)]
struct RecentTables {
    tables: Vec<(usize, ViewMoments)>,
    spare: Vec<Vec<f64>>,
}

impl RecentTables {
    /// Tables kept between pairs.
    const KEPT: usize = 2;

    /// View `v`'s table: the kept one, or a new one of `points` in `frame`.
    fn take_or_make(&mut self, v: usize, points: &[Vec2], frame: ImageTransform) -> ViewMoments {
        match self.tables.iter().position(|(w, _)| *w == v) {
            Some(k) => self.tables.remove(k).1,
            None => ViewMoments::in_frame(points, frame, self.spare.pop().unwrap_or_default()),
        }
    }

    /// Keep view `v`'s table, dropping the oldest beyond [`RecentTables::KEPT`] to the spares.
    fn keep(&mut self, v: usize, table: ViewMoments) {
        self.tables.push((v, table));
        if self.tables.len() > Self::KEPT {
            let (_, old) = self.tables.remove(0);
            self.spare.push(old.into_buffer());
        }
    }
}

/// [`try_estimate_links`] for the 8-point algorithm: each view in a pair is standardized once,
/// then every pair is fitted from the tables of its two views ([`ViewMoments`]: made within
/// each task for a chain, shared by consecutive pairs ([`RecentTables`]), and once per view
/// when there are more pairs than views) (checked
/// input: `m` views of the same `n ≥ 8` finite points, pairs of different views below `m`);
/// the Sampson RMS of each fit is measured only with `needs.residuals` (NaN otherwise), and
/// with `needs.hartley_frames` the given transforms are the tables' frames.
fn eight_point_links(
    pixels: &[Vec<Vec2>],
    transforms: &[ImageTransform],
    pairs: &[(usize, usize)],
    m: usize,
    needs: PairNeeds,
) -> Vec<Result<EstimatedLink>> {
    let mut used = vec![false; m];
    for &(i, j) in pairs {
        used[i] = true;
        used[j] = true;
    }
    // Each view's frame once: the given one, or Hartley's of its points.
    let frames: Vec<Option<ImageTransform>> = used
        .par_iter()
        .zip(pixels)
        .zip(transforms)
        .map(|((&u, x), t)| {
            u.then(|| match needs.hartley_frames {
                true => Some(*t),
                false => hartley_of(x).ok(),
            })
            .flatten()
        })
        .collect();
    // A view without a frame could not be standardized: its error is made again (it is
    // deterministic) for each pair that needs it.
    let frame = |v: usize| -> Result<ImageTransform> {
        match frames[v] {
            Some(t) => Ok(t),
            None => hartley_of(&pixels[v]).and_then(|_| {
                Err(MvgError::degenerate(
                    format!("view {v} could not be standardized"),
                    "check its points",
                ))
            }),
        }
    };
    // With few pairs per view (a chain: each view in at most about two) each task tabulates
    // its pairs' views in buffers it reuses, since the tables of all views at once
    // (5 n values each) would be megabytes written and read back from memory; with many (a
    // tree's candidate pairs) each view is tabulated once.
    let used_views = used.iter().filter(|u| **u).count();
    let shared: Option<Vec<Option<ViewMoments>>> = (pairs.len() > used_views).then(|| {
        frames
            .par_iter()
            .zip(pixels)
            .map(|(t, x)| t.map(|t| ViewMoments::in_frame(x, t, Vec::new())))
            .collect()
    });
    pairs
        .par_iter()
        .map_init(RecentTables::default, |recent, &(i, j)| {
            let (xi, xj) = (&pixels[i], &pixels[j]);
            let (ti, tj) = (frame(i)?, frame(j)?);
            let f = match shared.as_ref().map(|t| (&t[i], &t[j])) {
                Some((Some(mi), Some(mj))) => fundamental_8point_tabulated(xi, xj, mi, mj),
                _ => {
                    let mi = recent.take_or_make(i, xi, ti);
                    let mj = recent.take_or_make(j, xj, tj);
                    let f = fundamental_8point_tabulated(xi, xj, &mi, &mj);
                    recent.keep(i, mi);
                    recent.keep(j, mj);
                    f
                }
            };
            let f = f?;
            let fit = if needs.residuals {
                PairFit::from_fundamental(f, xi, xj)
            } else {
                PairFit {
                    f,
                    inliers: None,
                    rms_px: f64::NAN,
                }
            };
            link_of_fit(fit, pixels, transforms, (i, j))
        })
        .zip(pairs)
        .map(|(r, &(i, j))| r.map_err(|e| in_pair(e, i, j)))
        .collect()
}

/// [`try_estimate_links`], failing with the error of the first pair (in the order of `pairs`)
/// that could not be estimated.
pub fn estimate_links(
    pixels: &[Vec<Vec2>],
    transforms: &[ImageTransform],
    pairs: &[(usize, usize)],
    estimator: &dyn PairFundamental,
) -> Result<Vec<EstimatedLink>> {
    try_estimate_links(pixels, transforms, pairs, estimator)?
        .into_iter()
        .collect()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::factorize::depths::right_null_vector;
    use crate::geom::{Mat34, Vec4};
    use crate::standardize::hartley_of;
    use crate::tensor::{epipole, fundamental_from_cameras};
    use nalgebra::DMatrix;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn sampson_sum_is_the_sum_of_sampson_errors() {
        use crate::estimate::residuals::sampson_fundamental_sq;
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let f = Mat3::from_fn(|_, _| rng.random_range(-1.0..1.0));
        for n in [1usize, 7, 8, 2001] {
            let pts = |rng: &mut ChaCha8Rng| -> Vec<Vec2> {
                (0..n)
                    .map(|_| Vec2::new(rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0)))
                    .collect()
            };
            let (xi, xj) = (pts(&mut rng), pts(&mut rng));
            let plain: f64 = xi
                .iter()
                .zip(&xj)
                .map(|(a, b)| sampson_fundamental_sq(&f, a, b))
                .sum();
            let fast = sampson_sum(&f, &xi, &xj);
            assert!(
                (fast - plain).abs() <= 1e-12 * plain.abs(),
                "{n}: {fast} vs {plain}"
            );
        }
        // A correspondence at both epipoles with a nonzero residual is infinitely far.
        let g = Mat3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        assert!(sampson_sum(&g, &[Vec2::new(1.0, 2.0)], &[Vec2::new(3.0, 4.0)]).is_infinite());
    }

    /// A scene for the depth tests: true cameras and points, pixels `[view][point]`.
    pub(crate) struct TestScene {
        pub cams: Vec<Mat34>,
        pub points: Vec<Vec4>,
        pub pixels: Vec<Vec<Vec2>>,
    }

    impl TestScene {
        /// Hartley transforms of every view.
        pub fn transforms(&self) -> Vec<ImageTransform> {
            hartley_all(&self.pixels)
        }

        /// True depths of the standardized points `T (u, v, 1)`: `(P_i X_p)_3`.
        pub fn true_depths(&self) -> DMatrix<f64> {
            DMatrix::from_fn(self.cams.len(), self.points.len(), |i, p| {
                (self.cams[i] * self.points[p]).z
            })
        }
    }

    /// Cameras at distance 5 from the origin in random directions looking at it, points in
    /// the unit cube, exact pixels.
    pub(crate) fn random_scene(m: usize, n: usize, seed: u64) -> TestScene {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let k = Mat3::new(500.0, 0.0, 320.0, 0.0, 500.0, 240.0, 0.0, 0.0, 1.0);
        let cams: Vec<Mat34> = (0..m)
            .map(|_| {
                let c = nalgebra::Vector3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                )
                .normalize()
                    * 5.0;
                let up = nalgebra::Vector3::new(0.3, 0.1, 1.0);
                crate::camera::MetricCamera::look_at(k, c, nalgebra::Vector3::zeros(), up)
                    .unwrap()
                    .projection()
            })
            .collect();
        let points: Vec<Vec4> = (0..n)
            .map(|_| {
                Vec4::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    1.0,
                )
            })
            .collect();
        let pixels = project(&cams, &points);
        TestScene {
            cams,
            points,
            pixels,
        }
    }

    /// Pixels of every point in every camera.
    pub(crate) fn project(cams: &[Mat34], points: &[Vec4]) -> Vec<Vec<Vec2>> {
        cams.iter()
            .map(|p| {
                points
                    .iter()
                    .map(|x| {
                        let y = p * x;
                        Vec2::new(y.x / y.z, y.y / y.z)
                    })
                    .collect()
            })
            .collect()
    }

    /// A synthetic protocol scene as a [`TestScene`] with its measured pixels (complete
    /// tracks).
    pub(crate) fn from_synth(s: &crate::synth::Scene) -> TestScene {
        let cams = s.projective_cameras();
        let points = s.homogeneous_points();
        let pixels = (0..cams.len())
            .map(|i| {
                (0..points.len())
                    .map(|p| s.tracks.get(i, p).unwrap())
                    .collect()
            })
            .collect();
        TestScene {
            cams,
            points,
            pixels,
        }
    }

    pub(crate) fn hartley_all(px: &[Vec<Vec2>]) -> Vec<ImageTransform> {
        px.iter().map(|v| hartley_of(v).unwrap()).collect()
    }

    /// Largest `|r_ip r_00 / (r_i0 r_0p) − 1|` for `r = est / truth`: zero exactly when the
    /// two agree up to one factor per row and one per column.
    pub(crate) fn scale_mismatch(est: &DMatrix<f64>, truth: &DMatrix<f64>) -> f64 {
        let r = est.component_div(truth);
        let mut worst: f64 = 0.0;
        for i in 0..r.nrows() {
            for p in 0..r.ncols() {
                let q = r[(i, p)] * r[(0, 0)] / (r[(i, 0)] * r[(0, p)]);
                worst = worst.max((q - 1.0).abs());
            }
        }
        if worst.is_finite() {
            worst
        } else {
            f64::INFINITY
        }
    }

    /// RMS of `log|est/truth|` after removing the best row and column offsets (the two-way
    /// least-squares fit of a complete table), and the number of entries whose sign
    /// disagrees with the row/column sign pattern of the majority.
    pub(crate) fn log_depth_error(est: &DMatrix<f64>, truth: &DMatrix<f64>) -> (f64, usize) {
        let (m, n) = est.shape();
        let r = est.component_div(truth);
        // Signs: a row sign times a column sign explains a consistent sign pattern.
        let row_sign: Vec<f64> = (0..m).map(|i| r[(i, 0)].signum()).collect();
        let col_sign: Vec<f64> = (0..n).map(|p| r[(0, p)].signum() * row_sign[0]).collect();
        let flips = (0..m)
            .flat_map(|i| (0..n).map(move |p| (i, p)))
            .filter(|&(i, p)| r[(i, p)].signum() != row_sign[i] * col_sign[p])
            .count();
        let l = r.map(|v| v.abs().ln());
        let row_mean: Vec<f64> = (0..m).map(|i| l.row(i).mean()).collect();
        let col_mean: Vec<f64> = (0..n).map(|p| l.column(p).mean()).collect();
        let all = l.mean();
        let mut ss = 0.0;
        for i in 0..m {
            for p in 0..n {
                let e = l[(i, p)] - row_mean[i] - col_mean[p] + all;
                ss += e * e;
            }
        }
        ((ss / (m * n) as f64).sqrt(), flips)
    }

    fn scene(m: usize, n: usize, seed: u64) -> (Vec<Mat34>, Vec<Vec<Vec2>>) {
        let s = random_scene(m, n, seed);
        (s.cams, s.pixels)
    }

    fn parallel(a: &Mat3, b: &Mat3) -> f64 {
        let (a, b) = (a / a.norm(), b / b.norm());
        (a - b).norm().min((a + b).norm())
    }

    #[test]
    fn known_hartley_frames_and_skipped_residuals_change_no_link() {
        let (_, px) = scene(5, 30, 4);
        let ts = hartley_all(&px);
        let pairs = [(0, 1), (1, 2), (3, 2), (3, 4)];
        let plain = estimate_checked_links(
            &px,
            &ts,
            &pairs,
            &PairEstimator::EightPoint,
            PairNeeds::default(),
        )
        .unwrap();
        let lean = PairNeeds {
            residuals: false,
            hartley_frames: true,
        };
        let fast =
            estimate_checked_links(&px, &ts, &pairs, &PairEstimator::EightPoint, lean).unwrap();
        for (a, b) in plain.iter().zip(&fast) {
            let (a, b) = (a.as_ref().unwrap(), b.as_ref().unwrap());
            assert_eq!(a.link, b.link);
            assert_eq!(a.fit.f, b.fit.f);
            assert!(a.fit.rms_px.is_finite() && b.fit.rms_px.is_nan());
        }
    }

    #[test]
    fn standardized_fundamental_is_the_one_of_the_standardized_cameras() {
        let (cams, px) = scene(4, 20, 1);
        let ts = hartley_all(&px);
        let pairs = [(0, 1), (2, 1), (3, 0)];
        let links = estimate_links(&px, &ts, &pairs, &PairEstimator::EightPoint).unwrap();
        let x = standardized_points(&px, &ts);
        for (l, &(i, j)) in links.iter().zip(&pairs) {
            assert_eq!((l.link.parent, l.link.child), (i, j));
            let (pi, pj) = (ts[i].t * cams[i], ts[j].t * cams[j]);
            let want = fundamental_from_cameras(&pi, &pj);
            assert!(parallel(&l.link.f, &want) < 1e-9, "pair {i} {j}");
            assert!((l.link.f.norm() - 1.0).abs() < 1e-12);
            // Epipole: the standardized image of the parent's centre, as a direction.
            let e = epipole(&pi, &pj);
            assert!(l.link.epipole.cross(&(e / e.norm())).norm() < 1e-9);
            assert!((l.link.epipole.transpose() * l.link.f).norm() < 1e-12);
            // The standardized points satisfy the standardized constraint.
            for (a, b) in x[i].iter().zip(&x[j]) {
                assert!((b.transpose() * l.link.f * a)[0].abs() < 1e-9);
            }
            assert!(l.fit.rms_px < 1e-6);
            // Reversal: the right null vector is the other epipole.
            let r = l.link.reversed().unwrap();
            let e2 = epipole(&pj, &pi);
            assert!(r.epipole.cross(&(e2 / e2.norm())).norm() < 1e-9);
            assert!(
                right_null_vector(&l.link.f)
                    .unwrap()
                    .cross(&r.epipole)
                    .norm()
                    < 1e-12
            );
        }
        // The transform rule itself, for a random F.
        let f = Mat3::from_fn(|r, c| (r * 3 + c) as f64 - 3.7);
        let fs = fundamental_to_standardized(&f, &ts[0], &ts[1]);
        let (a, b) = (Vec3::new(10.0, 20.0, 1.0), Vec3::new(-5.0, 7.0, 1.0));
        let lhs = (ts[1].apply(&b).transpose() * fs * ts[0].apply(&a))[0];
        assert!((lhs - (b.transpose() * f * a)[0]).abs() < 1e-9 * f.norm() * 500.0);
    }

    #[test]
    fn every_estimator_and_a_closure_fit_exact_data() {
        let (_, px) = scene(3, 30, 2);
        let ts = hartley_all(&px);
        let pairs = [(0, 1), (1, 2)];
        let base = estimate_links(&px, &ts, &pairs, &PairEstimator::EightPoint).unwrap();
        let closure =
            |a: &[Vec2], b: &[Vec2]| crate::estimate::fundamental::fundamental_8point(a, b);
        for est in [
            &PairEstimator::Optimal as &dyn PairFundamental,
            &PairEstimation::new(PairEstimator::Robust, 0.5, 3),
            &closure,
        ] {
            let links = estimate_links(&px, &ts, &pairs, est).unwrap();
            for (a, b) in links.iter().zip(&base) {
                assert!(parallel(&a.link.f, &b.link.f) < 1e-7);
            }
        }
        assert_eq!(PairEstimator::parse("robust"), Some(PairEstimator::Robust));
        assert_eq!(
            PairEstimator::parse(PairEstimator::default().method()),
            Some(PairEstimator::EightPoint)
        );
        assert_eq!(PairEstimator::parse("7point"), None);
    }

    #[test]
    fn bad_input_is_refused_and_failures_name_the_pair() {
        let (_, px) = scene(3, 12, 3);
        let ts = hartley_all(&px);
        let e = &PairEstimator::EightPoint;
        assert!(estimate_links(&px[..1], &ts[..1], &[], e).is_err());
        assert!(estimate_links(&px, &ts[..2], &[(0, 1)], e).is_err());
        assert!(estimate_links(&px, &ts, &[(0, 3)], e).is_err());
        assert!(estimate_links(&px, &ts, &[(1, 1)], e).is_err());
        let mut ragged = px.clone();
        ragged[2].pop();
        assert!(estimate_links(&ragged, &ts, &[(0, 1)], e).is_err());
        let mut nan = px.clone();
        nan[1][4].x = f64::NAN;
        assert!(estimate_links(&nan, &ts, &[(0, 1)], e).is_err());
        let short: Vec<Vec<Vec2>> = px.iter().map(|v| v[..7].to_vec()).collect();
        assert!(estimate_links(&short, &ts, &[(0, 1)], e).is_err());
        // View 2's points all on a line: F between 1 and 2 is not determined.
        let mut flat = px.clone();
        for (k, p) in flat[2].iter_mut().enumerate() {
            *p = Vec2::new(k as f64, 2.0 * k as f64);
        }
        let ts2 = hartley_all(&flat);
        let all = try_estimate_links(&flat, &ts2, &[(0, 1), (1, 2)], e).unwrap();
        assert!(all[0].is_ok());
        let err = all[1].as_ref().unwrap_err().to_string();
        assert!(err.contains("view pair (1 → 2)"), "{err}");
        let first = estimate_links(&flat, &ts2, &[(0, 1), (1, 2)], e).unwrap_err();
        assert_eq!(first.to_string(), err);
        // A user estimator returning a zero matrix.
        let zero = |_: &[Vec2], _: &[Vec2]| Ok(Mat3::zeros());
        let err = estimate_links(&px, &ts, &[(2, 0)], &zero).unwrap_err();
        assert!(
            err.is_degenerate() && err.to_string().contains("(2 → 0)"),
            "{err}"
        );
    }
}
