//! Pairwise fundamental matrices and epipoles for the depth chain.
//!
//! For each view pair `(parent i, child j)` the fundamental matrix `F_ji` (`x_jᵀ F_ji x_i = 0`,
//! docs/conventions.md) is estimated from the pixel correspondences by a pluggable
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
use crate::estimate::fundamental::{fundamental_linear_raw, normalize_fundamental};
use crate::estimate::robust::{RobustFundamentalOptions, RobustOptions};
use crate::estimate::{estimate_fundamental, FundamentalMethod, RobustEstimation};
use crate::geom::{Mat3, Vec2};
use crate::standardize::{standardize_views, ImageTransform, Standardization, StandardizedViews};
use rayon::prelude::*;
use std::borrow::Cow;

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
}

/// The views whose pairs are fitted: the pixel points `pixels[i][p]` (complete tracks, finite)
/// and each view's Hartley standardization `H_i` with its points `H_i (u, v, 1)ᵀ`, computed
/// once for all the pairs of the view (the frames of the built-in 8-point algorithm).
#[derive(Debug, Clone)]
pub struct PairViews<'a> {
    /// `pixels[i][p]`: point `p` in view `i`.
    pub pixels: &'a [Vec<Vec2>],
    hartley: Cow<'a, StandardizedViews>,
}

impl<'a> PairViews<'a> {
    /// The views of `pixels`, each standardized by Hartley's scheme. Errors: a view whose
    /// points all coincide (degenerate).
    pub fn new(pixels: &'a [Vec<Vec2>]) -> Result<Self> {
        let hartley = Cow::Owned(standardize_views(pixels, Standardization::Hartley)?);
        Ok(PairViews { pixels, hartley })
    }

    /// The views of `pixels` with their Hartley standardization already computed.
    pub(crate) fn with_hartley(pixels: &'a [Vec<Vec2>], hartley: &'a StandardizedViews) -> Self {
        let hartley = Cow::Borrowed(hartley);
        PairViews { pixels, hartley }
    }

    /// The built-in 8-point fit of views `i ↔ j`: the linear fit with rank-2 projection in the
    /// Hartley frames ([`fundamental_linear_raw`]), returned to pixels as `H_jᵀ F' H_i`
    /// (unit norm, [`normalize_fundamental`]); what [`crate::estimate::fundamental::fundamental_8point`]
    /// computes, without standardizing and checking the two views again.
    pub fn eight_point(&self, i: usize, j: usize) -> Result<Mat3> {
        let (ti, tj) = (&self.hartley.transforms[i], &self.hartley.transforms[j]);
        let plane = |k: usize| -> Vec<Vec2> { self.hartley.x[k].iter().map(|y| y.xy()).collect() };
        let f = fundamental_linear_raw(&plane(i), &plane(j), None).ok_or_else(|| {
            MvgError::degenerate(
                "the 8-point design has more than one null vector: the pair admits many \
                 fundamental matrices (a dominant plane, repeated points or a critical surface)",
                "add correspondences off the dominant plane, spread over both images",
            )
        })?;
        Ok(normalize_fundamental(&(tj.t.transpose() * f * ti.t)))
    }
}

/// A way of estimating a pair's fundamental matrix `F_ji` (`x_jᵀ F x_i = 0`) from pixel
/// correspondences `xi[p] ↔ xj[p]`.
///
/// Implement [`PairFundamental::fundamental`]; override [`PairFundamental::fit`] to report an
/// inlier mask. Closures `Fn(&[Vec2], &[Vec2]) -> Result<Mat3> + Sync` implement it, as do
/// [`PairEstimator`] (default options) and [`PairEstimation`] (given options). `Sync`, because
/// the pairs are estimated in parallel.
pub trait PairFundamental: Sync {
    /// `F_ji` in pixels, any scale.
    fn fundamental(&self, xi: &[Vec2], xj: &[Vec2]) -> Result<Mat3>;

    /// `F_ji` with the correspondences it kept; by default all of them.
    fn fit(&self, xi: &[Vec2], xj: &[Vec2]) -> Result<PairFit> {
        Ok(PairFit {
            f: self.fundamental(xi, xj)?,
            inliers: None,
        })
    }

    /// The fit of views `i ↔ j` of `views`: by default [`PairFundamental::fit`] of their
    /// pixels; the built-in 8-point estimator uses [`PairViews::eight_point`].
    fn fit_views(&self, views: &PairViews<'_>, i: usize, j: usize) -> Result<PairFit> {
        self.fit(&views.pixels[i], &views.pixels[j])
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
        })
    }

    fn fit_views(&self, views: &PairViews<'_>, i: usize, j: usize) -> Result<PairFit> {
        match self.method {
            FundamentalMethod::EightPoint => Ok(PairFit {
                f: views.eight_point(i, j)?,
                inliers: None,
            }),
            _ => self.fit(&views.pixels[i], &views.pixels[j]),
        }
    }
}

impl PairFundamental for PairEstimator {
    fn fundamental(&self, xi: &[Vec2], xj: &[Vec2]) -> Result<Mat3> {
        Ok(self.fit(xi, xj)?.f)
    }

    fn fit(&self, xi: &[Vec2], xj: &[Vec2]) -> Result<PairFit> {
        PairEstimation::new(*self, 1.0, 0).fit(xi, xj)
    }

    fn fit_views(&self, views: &PairViews<'_>, i: usize, j: usize) -> Result<PairFit> {
        PairEstimation::new(*self, 1.0, 0).fit_views(views, i, j)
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
        MvgError::NotConverged { summary, reason } => MvgError::NotConverged {
            summary,
            reason: format!("{tag}: {reason}"),
        },
        other => other,
    }
}

/// A pair's fit in pixels moved to the standardized frames, with its epipole.
fn link_of_fit(
    fit: PairFit,
    transforms: &[ImageTransform],
    (i, j): (usize, usize),
) -> Result<EstimatedLink> {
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
/// `views`: the pixel points `pixels[i][p]` (complete tracks of `n ≥ 8` finite points in
/// `m ≥ 2` views) with their Hartley frames; `transforms[i]` the standardization `T_i` of view
/// `i` (one per view, finite and invertible); each `(parent, child)` of `pairs` (two different
/// views) gives `F_{child,parent}` (estimated from `pixels[parent] ↔ pixels[child]`) in the
/// standardized frames with its epipole `e_parent^child`.
pub fn try_estimate_links(
    views: &PairViews<'_>,
    transforms: &[ImageTransform],
    pairs: &[(usize, usize)],
    estimator: &dyn PairFundamental,
) -> Vec<Result<EstimatedLink>> {
    pairs
        .par_iter()
        .map(|&(i, j)| {
            estimator
                .fit_views(views, i, j)
                .and_then(|fit| link_of_fit(fit, transforms, (i, j)))
                .map_err(|e| in_pair(e, i, j))
        })
        .collect()
}

/// [`try_estimate_links`] of the views of `pixels` (preconditions as there), failing with the
/// error of the first pair (in the order of `pairs`) that could not be estimated, or of a view
/// whose points all coincide.
pub fn estimate_links(
    pixels: &[Vec<Vec2>],
    transforms: &[ImageTransform],
    pairs: &[(usize, usize)],
    estimator: &dyn PairFundamental,
) -> Result<Vec<EstimatedLink>> {
    try_estimate_links(&PairViews::new(pixels)?, transforms, pairs, estimator)
        .into_iter()
        .collect()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::factorize::depths::right_null_vector;
    use crate::geom::{Mat34, Vec3};
    use crate::standardize::hartley_of;
    use crate::synth::{cone, ConeParams, Noise, SynthOptions};
    use crate::tensor::{epipole, fundamental_from_cameras};
    use faer::Mat;

    pub(crate) use crate::testing::{project, TestScene};

    /// A noise-free protocol E scene of `m` views and `n` points (cameras in a cone of viewing
    /// directions around the unit ball) with its exact pixels.
    pub(crate) fn cone_scene(m: usize, n: usize, seed: u64) -> TestScene {
        let opts = SynthOptions::seeded(seed)
            .with_views(m)
            .with_points(n)
            .with_noise(Noise::None);
        TestScene::from_synth(&cone(&ConeParams::default(), &opts).unwrap())
    }

    /// A synthetic protocol scene as a [`TestScene`] with its measured pixels.
    pub(crate) fn from_synth(s: &crate::synth::Scene) -> TestScene {
        TestScene::from_synth(s)
    }

    pub(crate) fn hartley_all(px: &[Vec<Vec2>]) -> Vec<ImageTransform> {
        px.iter().map(|v| hartley_of(v).unwrap()).collect()
    }

    /// Largest `|r_ip r_00 / (r_i0 r_0p) − 1|` for `r = est / truth`: zero exactly when the
    /// two agree up to one factor per row and one per column.
    pub(crate) fn scale_mismatch(est: &Mat<f64>, truth: &Mat<f64>) -> f64 {
        let r = Mat::from_fn(est.nrows(), est.ncols(), |i, p| est[(i, p)] / truth[(i, p)]);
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

    pub(crate) use crate::testing::log_depth_error;

    fn scene(m: usize, n: usize, seed: u64) -> (Vec<Mat34>, Vec<Vec<Vec2>>) {
        let s = cone_scene(m, n, seed);
        (s.cams, s.pixels)
    }

    fn parallel(a: &Mat3, b: &Mat3) -> f64 {
        let (a, b) = (a / a.norm(), b / b.norm());
        (a - b).norm().min((a + b).norm())
    }

    #[test]
    fn standardized_fundamental_is_the_one_of_the_standardized_cameras() {
        let (cams, px) = scene(4, 20, 1);
        let ts = hartley_all(&px);
        let pairs = [(0, 1), (2, 1), (3, 0)];
        let links = estimate_links(&px, &ts, &pairs, &PairEstimator::EightPoint).unwrap();
        let x = crate::standardize::homogeneous_in_frames(&px, &ts);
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
    fn failures_name_the_pair() {
        let (_, px) = scene(3, 12, 3);
        let ts = hartley_all(&px);
        let e = &PairEstimator::EightPoint;
        // View 2's points all on a line: F between 1 and 2 is not determined.
        let mut flat = px.clone();
        for (k, p) in flat[2].iter_mut().enumerate() {
            *p = Vec2::new(k as f64, 2.0 * k as f64);
        }
        let ts2 = hartley_all(&flat);
        let views = PairViews::new(&flat).unwrap();
        let all = try_estimate_links(&views, &ts2, &[(0, 1), (1, 2)], e);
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
