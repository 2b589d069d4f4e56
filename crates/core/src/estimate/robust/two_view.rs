//! Robust two-view estimation: the fundamental matrix (7-point samples, DEGENSAC repair,
//! GRIC model selection against a homography) and plane homographies (4-point samples).
//!
//! Coordinates: each image is Hartley-standardized once (`x' = T x`), every solver runs on the
//! standardized points, and the residuals are the Sampson errors **measured in pixels**: with
//! `s_i`, `s_j` the two standardizing scales the pixel Jacobian is the standardized one times
//! `diag(s_i, s_i, s_j, s_j)`, which gives exactly the pixel Sampson error of the pixel model
//! (the algebraic residuals of the two frames differ by a constant factor, to which Sampson's
//! `cᵀ (J Jᵀ)⁻¹ c` is invariant). Thresholds therefore stay in pixels (`σ √χ²_r(q)`) whatever
//! the two scales. Models are returned to pixels as `F = T_jᵀ F' T_i`, `H = T_j⁻¹ H' T_i`,
//! with the scale and sign conventions of [`normalize_fundamental`] and
//! [`normalize_homography`].

use super::chi2::chi2_quantile;
use super::degensac::{compatible_homography, fundamental_from_parallax, left_epipole, TRIPLETS};
use super::engine::{lo_msac, RobustOptions, RobustOutcome, RobustProblem};
use super::gric::gric;
use super::local::{inlier_mask, reweighted_least_squares, score};
use super::parallax::{gate_standardized, GateRules, ParallaxGate};
use super::prosac::binomial_upper_quantile;
use crate::error::{MvgError, Result};
use crate::estimate::fundamental::{
    fundamental_7point_raw, fundamental_linear_raw, fundamental_optimal, normalize_fundamental,
    OptimalMethod, OptimalOptions,
};
use crate::estimate::homography::{
    homography_4point_raw, homography_dlt_raw, normalize_homography,
};
use crate::estimate::residuals::{sampson_fundamental_scaled_sq, sampson_homography_scaled_sq};
use crate::geom::{hom, Mat3, Vec2, Vec3};
use crate::optimize::SolverOptions;
use crate::standardize::{hartley_of, ImageTransform};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// Corresponding points of `V` images (pairs for `F` and `H`, triples for the trifocal
/// tensor) in standardized coordinates, with what is needed to measure residuals in pixels.
pub(crate) struct Standardized<const V: usize> {
    /// Standardized points of each view, `x' = T x`.
    pub x: [Vec<Vec2>; V],
    /// The standardizing transform `T` of each view.
    pub t: [ImageTransform; V],
    /// Squared standardizing scales `s²` of each view (standardized units per pixel).
    pub s2: [f64; V],
    /// `1/σ²` in px⁻².
    pub inv_sigma2: f64,
}

/// Two images' correspondences `x[0][k] ↔ x[1][k]` in standardized coordinates.
pub(crate) type TwoViewData = Standardized<2>;

impl<const V: usize> Standardized<V> {
    /// Validate and standardize the pixel points of each view (`views[v][k]` is the point of
    /// datum `k` in view `v`) with noise `sigma_px`.
    ///
    /// Errors: [`MvgError::InvalidInput`] when the views' lengths differ, a coordinate is not
    /// finite or `sigma_px` is not positive; [`MvgError::Degenerate`] when there are no points
    /// or all points of an image coincide.
    pub(crate) fn new(views: [&[Vec2]; V], sigma_px: f64) -> Result<Self> {
        let lengths = views.map(<[Vec2]>::len);
        if lengths.iter().any(|&n| n != lengths[0]) {
            return Err(MvgError::argument(
                "points",
                format!("point lists differ in length: {lengths:?}"),
            ));
        }
        let names = ["xi", "xj", "xk"];
        crate::estimate::pairs::check_finite(&std::array::from_fn::<_, V, _>(|v| {
            (names[v], views[v])
        }))?;
        crate::estimate::pairs::check_sigma(sigma_px)?;
        let mut t = Vec::with_capacity(V);
        for x in views {
            t.push(hartley_of(x)?);
        }
        let t: [ImageTransform; V] = t.try_into().expect("one transform per view");
        Ok(Self {
            x: std::array::from_fn(|v| views[v].iter().map(|p| t[v].apply_point(p)).collect()),
            s2: t.map(|tv| tv.scale() * tv.scale()),
            t,
            inv_sigma2: 1.0 / (sigma_px * sigma_px),
        })
    }

    /// Number of correspondences.
    pub(crate) fn len(&self) -> usize {
        self.x[0].len()
    }

    /// True when two correspondences of `sample` share a point in one of the images.
    pub(super) fn has_repeated_point(&self, sample: &[usize]) -> bool {
        sample.iter().enumerate().any(|(n, &a)| {
            sample[n + 1..].iter().any(|&b| {
                self.x
                    .iter()
                    .any(|view| (view[a] - view[b]).norm_squared() < 1e-24)
            })
        })
    }
}

impl TwoViewData {
    /// Sampson error of correspondence `k` under a standardized `F'`, in px², over `σ²`
    /// ([`sampson_fundamental_scaled_sq`] with the standardizing scales).
    #[inline]
    pub(crate) fn sampson_f(&self, f: &Mat3, k: usize) -> f64 {
        sampson_fundamental_scaled_sq(f, &self.x[0][k], &self.x[1][k], self.scales())
            * self.inv_sigma2
    }

    /// Sampson error of correspondence `k` under a standardized `H'`, in px², over `σ²`
    /// ([`sampson_homography_scaled_sq`] with the standardizing scales).
    #[inline]
    pub(crate) fn sampson_h(&self, h: &Mat3, k: usize) -> f64 {
        sampson_homography_scaled_sq(h, &self.x[0][k], &self.x[1][k], self.scales())
            * self.inv_sigma2
    }

    /// The squared standardizing scales `(s_i², s_j²)`.
    fn scales(&self) -> (f64, f64) {
        (self.s2[0], self.s2[1])
    }

    /// A standardized `F'` in pixels: `normalize_fundamental(T_jᵀ F' T_i)`.
    pub(crate) fn fundamental_to_pixels(&self, f: &Mat3) -> Mat3 {
        normalize_fundamental(&(self.t[1].t.transpose() * f * self.t[0].t))
    }

    /// A standardized `H'` in pixels: `normalize_homography(T_j⁻¹ H' T_i)`.
    pub(crate) fn homography_to_pixels(&self, h: &Mat3) -> Mat3 {
        normalize_homography(&(self.t[1].t_inv * h * self.t[0].t))
    }

    /// The standardized points of the correspondences `idx`.
    fn gather(&self, idx: &[usize]) -> (Vec<Vec2>, Vec<Vec2>) {
        (
            idx.iter().map(|&k| self.x[0][k]).collect(),
            idx.iter().map(|&k| self.x[1][k]).collect(),
        )
    }

    /// Correspondence `k` in homogeneous standardized coordinates.
    pub(crate) fn homogeneous(&self, k: usize) -> (Vec3, Vec3) {
        (hom(&self.x[0][k]), hom(&self.x[1][k]))
    }
}

/// All 4-element subsets of `0..n` in lexicographic order.
fn four_subsets(n: usize) -> impl Iterator<Item = [usize; 4]> {
    (0..n).flat_map(move |a| {
        ((a + 1)..n).flat_map(move |b| {
            ((b + 1)..n).flat_map(move |c| ((c + 1)..n).map(move |d| [a, b, c, d]))
        })
    })
}

/// Square roots of the engine's weights: the engine minimizes `Σ w e²`, the linear solvers
/// multiply each row by their weight.
pub(super) fn row_weights(weights: Option<&[f64]>) -> Option<Vec<f64>> {
    weights.map(|w| w.iter().map(|v| v.max(0.0).sqrt()).collect())
}

/// Relative cost (and step) change at which the Sampson refinement of local optimization
/// ([`RobustProblem::polish`]) stops: the truncated costs of rival models differ by whole
/// units, so a refinement to `10⁻⁶` of the cost decides between them as well as one to
/// rounding.
const POLISH_TOLERANCE: f64 = 1e-6;

/// The fundamental matrix as a [`RobustProblem`] in standardized coordinates.
#[derive(Clone, Copy)]
pub(crate) struct FundamentalProblem<'a> {
    data: &'a TwoViewData,
    /// Threshold on the σ-normalized homography Sampson error (χ²₂ quantile) for DEGENSAC.
    h_threshold_sq: f64,
    confidence: f64,
    /// Correspondences left out (`excluded[k]`): their residual is `+∞`, so they count as
    /// outliers at the full truncated cost and never enter a fit.
    excluded: Option<&'a [bool]>,
}

impl FundamentalProblem<'_> {
    /// A homography on which ≥ 5 of the 7 sample correspondences lie, if any: first the
    /// homographies compatible with `f` through the five DEGENSAC triplets, then those of the
    /// 35 four-point subsets. Consistency is tested at 4× the homography threshold (2σ·√χ²₂):
    /// a 7-point `F` of a nearly planar noisy sample is badly conditioned and so are the
    /// homographies derived from it, and a false alarm only costs a repair attempt that the
    /// engine discards if it does not score better.
    fn sample_plane(&self, sample: &[usize], f: &Mat3) -> Option<Mat3> {
        let loose = 4.0 * self.h_threshold_sq;
        let supported = |h: &Mat3| {
            sample
                .iter()
                .filter(|&&k| self.data.sampson_h(h, k) < loose)
                .count()
                >= 5
        };
        let pts: Vec<(Vec3, Vec3)> = sample.iter().map(|&k| self.data.homogeneous(k)).collect();
        if let Some(e) = left_epipole(f) {
            let compatible = TRIPLETS.iter().find_map(|t| {
                let h = compatible_homography(f, &e, &t.map(|n| pts[n].0), &t.map(|n| pts[n].1))?;
                supported(&h).then_some(h)
            });
            if compatible.is_some() {
                return compatible;
            }
        }
        four_subsets(sample.len()).find_map(|q| {
            let idx = q.map(|n| sample[n]);
            let (a, b) = self.data.gather(&idx);
            let h = homography_4point_raw(&a, &b)?;
            supported(&h).then_some(h)
        })
    }

    /// Refit `h` by DLT to its support at thresholds shrinking from 4× to 1× the homography
    /// threshold (the sample's `h` may be rough, see [`Self::sample_plane`]); stops early when
    /// the support is too small for a fit.
    fn refine_plane(&self, mut h: Mat3) -> Mat3 {
        for factor in [4.0, 2.0, 1.0, 1.0] {
            let threshold = factor * self.h_threshold_sq;
            let support: Vec<usize> = (0..self.data.len())
                .filter(|&k| self.data.sampson_h(&h, k) < threshold)
                .collect();
            let (a, b) = self.data.gather(&support);
            match homography_dlt_raw(&a, &b, None) {
                Some(refit) => h = refit,
                None => break,
            }
        }
        h
    }

    /// Plane and parallax: `F = [e]× H` with `e` from pairs of correspondences off the plane,
    /// chosen by an inner RANSAC scored (MSAC) on the off-plane correspondences — the plane's
    /// correspondences satisfy every such `F` and cannot discriminate. Adaptive stop with the
    /// off-plane inlier ratio, at most 500 pairs.
    fn plane_and_parallax(&self, h: &Mat3, threshold_sq: f64, seed: u64) -> Option<Mat3> {
        let off: Vec<usize> = (0..self.data.len())
            .filter(|&k| self.data.sampson_h(h, k) >= self.h_threshold_sq)
            .collect();
        if off.len() < 2 {
            return None;
        }
        let pts: Vec<(Vec3, Vec3)> = off.iter().map(|&k| self.data.homogeneous(k)).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let pairs = off.len() * (off.len() - 1) / 2;
        let mut budget = pairs.min(500);
        let mut best: Option<(f64, Mat3)> = None;
        let mut drawn = 0;
        while drawn < budget {
            drawn += 1;
            let a = rng.random_range(0..off.len());
            let mut b = rng.random_range(0..off.len() - 1);
            if b >= a {
                b += 1;
            }
            let Some(f) = fundamental_from_parallax(h, &pts[a], &pts[b]) else {
                continue;
            };
            let (mut cost, mut inliers) = (0.0, 0usize);
            for &k in &off {
                let r = self.data.sampson_f(&f, k);
                if r < threshold_sq {
                    cost += r;
                    inliers += 1;
                } else {
                    cost += threshold_sq;
                }
            }
            if best.as_ref().is_none_or(|(c, _)| cost < *c) {
                best = Some((cost, f));
                let eps = inliers as f64 / off.len() as f64;
                let p_good = eps * eps;
                if p_good >= 1.0 {
                    break;
                }
                if p_good > 0.0 {
                    let needed = ((1.0 - self.confidence).ln() / (-p_good).ln_1p()).ceil();
                    budget = budget.min(needed.max(1.0) as usize);
                }
            }
        }
        best.map(|(_, f)| f)
    }
}

impl RobustProblem for FundamentalProblem<'_> {
    type Model = Mat3;

    fn len(&self) -> usize {
        self.data.len()
    }

    fn sample_size(&self) -> usize {
        7
    }

    fn fit_sample(&self, sample: &[usize], out: &mut Vec<Mat3>) {
        let (a, b) = self.data.gather(sample);
        fundamental_7point_raw(&a, &b, out);
    }

    fn fit_inliers(&self, inliers: &[usize], weights: Option<&[f64]>) -> Option<Mat3> {
        let (a, b) = self.data.gather(inliers);
        fundamental_linear_raw(&a, &b, row_weights(weights).as_deref())
    }

    /// The minimum of the Sampson error in pixels on the rank-2 manifold over `inliers`
    /// ([`fundamental_optimal`], reduced, started from `f`): the error the search scores. On a
    /// few dozen matches of a nearly planar scene the linear fits and the rank-2 projection
    /// stop far from it, and the search would compare the basins of rival `F` by costs that
    /// are not their minima.
    fn polish(&self, f: &Mat3, inliers: &mut dyn FnMut() -> Vec<usize>) -> Option<Mat3> {
        let inliers = inliers();
        if inliers.len() <= self.sample_size() {
            return None;
        }
        let (a, b) = self.data.gather(&inliers);
        let [ti, tj] = &self.data.t;
        let to_pixels = |t: &ImageTransform, x: &[Vec2]| -> Vec<Vec2> {
            x.iter()
                .map(|p| {
                    let v = t.t_inv * hom(p);
                    Vec2::new(v.x / v.z, v.y / v.z)
                })
                .collect()
        };
        let options = OptimalOptions {
            method: OptimalMethod::Reduced,
            initial: Some(tj.t.transpose() * f * ti.t),
            solver: SolverOptions {
                cost_tolerance: POLISH_TOLERANCE,
                step_tolerance: POLISH_TOLERANCE,
                ..SolverOptions::default()
            },
        };
        // σ only scales the cost: the minimizer is the same for any value.
        let fit =
            fundamental_optimal(&to_pixels(ti, &a), &to_pixels(tj, &b), 1.0, &options).ok()?;
        Some(normalize_fundamental(
            &(tj.t_inv.transpose() * fit.f * ti.t_inv),
        ))
    }

    fn residual_sq(&self, f: &Mat3, index: usize) -> f64 {
        if self.excluded.is_some_and(|e| e[index]) {
            f64::INFINITY
        } else {
            self.data.sampson_f(f, index)
        }
    }

    fn residual_dof(&self) -> usize {
        1
    }

    fn sample_is_degenerate(&self, sample: &[usize]) -> bool {
        self.data.has_repeated_point(sample)
    }

    /// DEGENSAC: if ≥ 5 of the sample's 7 correspondences lie on one homography compatible
    /// with `f`, the sample is dominated by a plane and `f` is fixed only by its two other
    /// correspondences; offer the plane-and-parallax `F` instead.
    fn repair_degenerate_sample(
        &self,
        sample: &[usize],
        f: &Mat3,
        threshold_sq: f64,
        seed: u64,
    ) -> Option<Vec<Mat3>> {
        let h = self.sample_plane(sample, f)?;
        let h = self.refine_plane(h);
        Some(
            self.plane_and_parallax(&h, threshold_sq, seed)
                .into_iter()
                .collect(),
        )
    }

    fn sample_cost(&self) -> f64 {
        200.0
    }

    fn model_name(&self) -> &str {
        "fundamental matrix"
    }

    fn data_name(&self) -> &str {
        "correspondences"
    }
}

/// A plane homography as a [`RobustProblem`] over a subset of the correspondences.
pub(crate) struct HomographyProblem<'a> {
    data: &'a TwoViewData,
    /// The correspondences searched (datum `n` of the problem is `indices[n]`).
    indices: Vec<usize>,
}

impl RobustProblem for HomographyProblem<'_> {
    type Model = Mat3;

    fn len(&self) -> usize {
        self.indices.len()
    }

    fn sample_size(&self) -> usize {
        4
    }

    fn fit_sample(&self, sample: &[usize], out: &mut Vec<Mat3>) {
        let idx: Vec<usize> = sample.iter().map(|&n| self.indices[n]).collect();
        let (a, b) = self.data.gather(&idx);
        out.extend(homography_4point_raw(&a, &b));
    }

    fn fit_inliers(&self, inliers: &[usize], weights: Option<&[f64]>) -> Option<Mat3> {
        let idx: Vec<usize> = inliers.iter().map(|&n| self.indices[n]).collect();
        let (a, b) = self.data.gather(&idx);
        homography_dlt_raw(&a, &b, row_weights(weights).as_deref())
    }

    fn residual_sq(&self, h: &Mat3, index: usize) -> f64 {
        self.data.sampson_h(h, self.indices[index])
    }

    fn residual_dof(&self) -> usize {
        2
    }

    /// Repeated points, and samples whose four triangles change orientation inconsistently
    /// between the images: a plane seen by two cameras with the points in front of both maps
    /// every triangle with one common orientation sign (`det H` for the plane), so mixed
    /// signs mean the sample contains an outlier (or a fold no camera pair can produce).
    fn sample_is_degenerate(&self, sample: &[usize]) -> bool {
        let idx: Vec<usize> = sample.iter().map(|&n| self.indices[n]).collect();
        if self.data.has_repeated_point(&idx) {
            return true;
        }
        let signs = [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]].map(|[a, b, c]| {
            let tri = |p: &[Vec2]| {
                let (pa, pb, pc) = (p[idx[a]], p[idx[b]], p[idx[c]]);
                (pb - pa).perp(&(pc - pa))
            };
            tri(&self.data.x[0]) * tri(&self.data.x[1])
        });
        !(signs.iter().all(|&s| s > 0.0) || signs.iter().all(|&s| s < 0.0))
    }

    fn sample_cost(&self) -> f64 {
        60.0
    }

    fn model_name(&self) -> &str {
        "homography"
    }

    fn data_name(&self) -> &str {
        "correspondences"
    }
}

/// How well a homography explains the data a fundamental matrix was fitted to (serialized
/// with non-finite GRIC values as `null`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TwoViewDegeneracy {
    /// GRIC of `F` (`d = 3`, `k = 7`, `r = 4`) on the `F` inliers, σ-normalized Sampson errors.
    pub gric_f: f64,
    /// GRIC of the best homography (`d = 2`, `k = 8`) on the same data (`+∞` when no
    /// homography is supported by at least 7 of them).
    pub gric_h: f64,
    /// Correspondences (of all) whose homography Sampson error is below `σ √χ²₂(q)`.
    pub homography_inliers: usize,
    /// The best homography in pixels (`x_j ≃ H x_i`, [`normalize_homography`]), if one was found.
    #[serde(serialize_with = "crate::estimate::serialize::optional_matrix")]
    pub homography: Option<Mat3>,
    /// `gric_h < gric_f`, or the homography explains ≥ 90 % of the `F` inliers.
    pub dominant_plane: bool,
    /// `F` inliers with clear parallax off the homography (homography Sampson error above 4×
    /// its threshold, i.e. more than `2σ √χ²₂(q)` off): the correspondences that fix the
    /// epipole when a plane dominates.
    pub parallax_inliers: usize,
    /// The most such inliers an `F = [e]× H` with a random epipole would collect by chance
    /// (binomial 0.999-quantile, with the consistency rate measured over random epipoles
    /// from pairs of the parallax correspondences). `parallax_inliers` at or below it means
    /// that `F` is not determined by the data beyond the homography.
    pub parallax_chance_limit: usize,
    /// The returned `F` came from DEGENSAC's plane and parallax (`F = [e]× H`, then local
    /// optimization): a sample was dominated by one plane and `F` was rebuilt from it.
    pub plane_and_parallax_used: bool,
    /// Correspondences consistent with `F` only through a singular branch of the epipolar
    /// variety or with an implausible orientation, removed from the inliers by the parallax
    /// gate ([`ParallaxGate`]); 0 when the gate did not run.
    pub parallax_gated: usize,
    /// Of those, the correspondences rejected only because their position along the epipolar
    /// line lies far outside the inliers' relief about their best plane
    /// ([`ParallaxGate::relief`]); the test that acts when the epipoles are far away.
    pub relief_gated: usize,
    /// A plain-language summary for the caller (ending with the parallax gate's summary when
    /// it rejected correspondences).
    pub note: String,
}

/// Separates the parallax gate's summary from the rest of [`TwoViewDegeneracy::note`].
const GATE_NOTE_SEPARATOR: &str = "; parallax gate";

impl TwoViewDegeneracy {
    /// Record the outcome of a parallax gate: `parallax_gated` becomes its count and, when it
    /// rejected correspondences, its summary replaces any earlier gate summary at the end of
    /// `note`.
    pub fn record_parallax_gate(&mut self, gate: &ParallaxGate) {
        self.parallax_gated = gate.count;
        self.relief_gated = gate.relief;
        if let Some(at) = self.note.find(GATE_NOTE_SEPARATOR) {
            self.note.truncate(at);
        }
        if gate.count > 0 {
            self.note = format!("{}; {}", self.note, gate.note);
        }
    }
}

/// A robustly estimated fundamental matrix.
#[derive(Debug, Clone, PartialEq)]
pub struct RobustFundamental {
    /// `F` in pixels, `x_jᵀ F x_i = 0`, unit Frobenius norm, largest entry positive.
    pub f: Mat3,
    /// The search, with its model in pixels too.
    pub outcome: RobustOutcome<Mat3>,
    /// Model selection against a homography.
    pub degeneracy: TwoViewDegeneracy,
    /// The parallax gate: the consensus matches rejected for an implausible relative depth or
    /// orientation (already removed from `outcome.inliers`, and `F` re-optimized without
    /// them).
    pub parallax: ParallaxGate,
}

/// Ratio of H to F inliers from which a plane counts as dominant even if GRIC prefers F.
const DOMINANT_RATIO: f64 = 0.9;

/// Smallest share of the F inliers a plane must carry for the model-selection search to be
/// sure (at the requested confidence) of finding it.
const MIN_PLANE_SHARE: f64 = 0.3;

/// Options of [`ransac_fundamental`]: the search's, and those of the fundamental matrix alone.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RobustFundamentalOptions {
    /// The LO-MSAC search (its seed and cap also drive the homography search of the model
    /// selection).
    pub search: RobustOptions,
    /// The parallax gate's tests ([`super::parallax`]), run on the consensus after the
    /// search and on the inliers of every refit: [`GateRules::DepthAndRelief`] by default.
    pub parallax_gate: GateRules,
}

impl RobustFundamentalOptions {
    /// Check the options against `n` correspondences ([`RobustOptions::validate`]).
    pub fn validate(&self, n: usize) -> Result<()> {
        self.search.validate(n)
    }
}

/// Robust fundamental matrix `x_jᵀ F x_i = 0` from pixel correspondences `xi[k] ↔ xj[k]`
/// with noise `sigma_px` (px per coordinate).
///
/// LO-MSAC ([`lo_msac`]) over 7-point samples in standardized coordinates, residual the
/// Sampson error in pixels over `σ` (threshold `σ √χ²₁(q)`), least squares by the weighted
/// linear 8-point fit, DEGENSAC plane-and-parallax repair of plane-dominated samples. Then
/// model selection: the best homography among the `F` inliers (LO-MSAC over 4-point samples,
/// capped at the hypotheses needed to find a plane carrying 30 % of them) and GRIC of both on
/// those inliers. A dominant plane is **flagged**, not refused: `F` is
/// then determined only by the correspondences off the plane (if any), which the note says.
///
/// Then (unless a plane dominates, or [`RobustFundamentalOptions::parallax_gate`] is
/// [`GateRules::Off`]) the parallax gate ([`super::parallax`]) under the chosen rules:
/// consensus matches whose orientation — the sign of `Z_i/Z_j` in
/// `e_j × x̃_j = det(K_j) (Z_i/Z_j) F x̃_i` — puts the point behind a camera (and, with
/// [`GateRules::DepthAndRelief`], the default, those whose relative depth or relief lies far
/// outside the scene's range) are removed from the inliers and `F` is
/// refitted without them by the reweighted least squares of local optimization (up to
/// [`GATE_ROUNDS`] rounds, each re-gating the new inliers). The matches tested are the inliers
/// and those within [`GATE_REACH`] of the threshold, which a later refit could admit.
/// Such matches typically have one point near an epipole, where every partner is
/// epipolar-consistent; they are reported in `parallax` and counted in
/// `degeneracy.parallax_gated`.
///
/// Errors: [`MvgError::InvalidInput`] for mismatched lengths, non-finite coordinates, a
/// `sigma_px` that is not finite and positive, or bad options; [`MvgError::Degenerate`] when
/// all points of an image coincide, there are fewer than 7 correspondences, or no `F` is
/// supported by at least `min_inliers` (default 10).
pub fn ransac_fundamental(
    xi: &[Vec2],
    xj: &[Vec2],
    sigma_px: f64,
    options: &RobustFundamentalOptions,
) -> Result<RobustFundamental> {
    let data = TwoViewData::new([xi, xj], sigma_px)?;
    let search = &options.search;
    let rules = options.parallax_gate;
    let h_threshold_sq = chi2_quantile(2, search.threshold_quantile);
    let problem = FundamentalProblem {
        data: &data,
        h_threshold_sq,
        confidence: search.confidence,
        excluded: None,
    };
    let outcome = lo_msac(&problem, search)?;
    let mut degeneracy = assess_degeneracy(&data, &outcome, search, h_threshold_sq)?;
    let (outcome, parallax) = if degeneracy.dominant_plane && rules != GateRules::Off {
        (
            outcome,
            ParallaxGate::not_applied("a plane dominates the inliers"),
        )
    } else {
        apply_parallax_gate(&problem, outcome, rules)
    };
    degeneracy.record_parallax_gate(&parallax);
    let outcome = outcome.map_model(|f| data.fundamental_to_pixels(&f));
    Ok(RobustFundamental {
        f: outcome.model,
        outcome,
        degeneracy,
        parallax,
    })
}

/// The parallax gate after the search tests the matches whose σ-normalized squared Sampson
/// error is below `GATE_REACH · t²` (within 3× the inlier threshold): besides the inliers,
/// those that the refits could turn into inliers.
pub const GATE_REACH: f64 = 9.0;

/// Rounds of parallax gating and local optimization after the search; matches the last
/// gate still rejects are removed from the inliers without a further optimization.
pub const GATE_ROUNDS: usize = 3;

/// The parallax gate on the search outcome (standardized `F`): gate the inliers and the
/// matches within reach of them ([`GATE_REACH`]), refit without the gated ones by the
/// reweighted least squares of local optimization, re-gate, for at most [`GATE_ROUNDS`]
/// refits. The outcome's model, inliers, inlier count and score are those without the
/// gated matches (scored as outliers); its counters include the extra work.
fn apply_parallax_gate(
    problem: &FundamentalProblem,
    mut outcome: RobustOutcome<Mat3>,
    rules: GateRules,
) -> (RobustOutcome<Mat3>, ParallaxGate) {
    let data = problem.data;
    let n = data.len();
    let t2 = outcome.threshold_sq;
    // Tested: the matches within √GATE_REACH times the inlier threshold and not yet gated —
    // those a refit (here or the total-distribution one of the caller) could make inliers.
    let reach = |masked: &FundamentalProblem, model: &Mat3| -> Vec<bool> {
        (0..n)
            .map(|k| masked.residual_sq(model, k) < GATE_REACH * t2)
            .collect()
    };
    let tested = reach(problem, &outcome.model);
    let mut total = gate_standardized(data, &outcome.model, &outcome.inliers, &tested, rules);
    if !total.applied || total.count == 0 {
        return (outcome, total);
    }
    let mut excluded = total.gated.clone();
    for round in 0..=GATE_ROUNDS {
        let masked = FundamentalProblem {
            excluded: Some(&excluded),
            ..*problem
        };
        let mut evaluations = 0;
        let start = score(&masked, outcome.model, t2, &mut evaluations);
        if round == GATE_ROUNDS {
            // Out of rounds: the last rejections leave the inliers without a new fit.
            outcome.inliers = inlier_mask(&masked, &outcome.model, t2);
            outcome.inlier_count = start.inliers;
            outcome.score = start.cost;
            outcome.residual_evaluations += evaluations + n;
            break;
        }
        let best =
            reweighted_least_squares(&masked, &start.model, start.cost, t2, &mut evaluations)
                .unwrap_or(start);
        outcome.inliers = inlier_mask(&masked, &best.model, t2);
        evaluations += n;
        outcome.model = best.model;
        outcome.inlier_count = best.inliers;
        outcome.score = best.cost;
        outcome.residual_evaluations += evaluations;
        outcome.local_optimizations += 1;
        let again = gate_standardized(
            data,
            &outcome.model,
            &outcome.inliers,
            &reach(&masked, &outcome.model),
            rules,
        );
        if !again.applied || again.count == 0 {
            break;
        }
        total = total.then(&again);
        excluded.clone_from(&total.gated);
    }
    (outcome, total)
}

/// GRIC and inlier ratios of `F` against the best homography among its inliers.
fn assess_degeneracy(
    data: &TwoViewData,
    outcome: &RobustOutcome<Mat3>,
    options: &RobustOptions,
    h_threshold_sq: f64,
) -> Result<TwoViewDegeneracy> {
    let f_inliers = outcome.inlier_indices();
    let h_problem = HomographyProblem {
        data,
        indices: f_inliers.clone(),
    };
    // Only a plane carrying a large share of the F inliers matters here, so the search is
    // capped at the hypotheses that find one carrying 30 % of them with the requested
    // confidence; without the cap a scene with no plane would run to `max_trials`.
    let plane_search_cap =
        ((1.0 - options.confidence).ln() / (-MIN_PLANE_SHARE.powi(4)).ln_1p()).ceil() as usize;
    let h_options = RobustOptions {
        max_trials: options.max_trials.min(plane_search_cap.max(1)),
        seed: options.seed ^ 0x484f_4d4f_4752_4150,
        scores: options
            .scores
            .as_ref()
            .map(|s| f_inliers.iter().map(|&k| s[k]).collect()),
        ..options.clone()
    };
    let h = match lo_msac(&h_problem, &h_options) {
        Ok(found) => Some(found.model),
        Err(e) if e.is_degenerate() => None,
        Err(e) => return Err(e),
    };
    let f = &outcome.model;
    let r_f: Vec<f64> = f_inliers.iter().map(|&k| data.sampson_f(f, k)).collect();
    let gric_f = gric(&r_f, 3, 7, 4);
    let (gric_h, homography_inliers, on_plane) = match &h {
        Some(h) => {
            let r_h: Vec<f64> = f_inliers.iter().map(|&k| data.sampson_h(h, k)).collect();
            let on_plane = r_h.iter().filter(|&&r| r < h_threshold_sq).count();
            let all = (0..data.len())
                .filter(|&k| data.sampson_h(h, k) < h_threshold_sq)
                .count();
            (gric(&r_h, 2, 8, 4), all, on_plane)
        }
        None => (f64::INFINITY, 0, 0),
    };
    let ratio = on_plane as f64 / f_inliers.len().max(1) as f64;
    let dominant_plane = gric_h < gric_f || ratio >= DOMINANT_RATIO;
    let plane_and_parallax_used = outcome.model_from_repair;
    let parallax = match &h {
        Some(h) => parallax_support(
            data,
            f,
            h,
            h_threshold_sq,
            outcome.threshold_sq,
            options.seed,
        ),
        None => ParallaxSupport::default(),
    };
    let determined = parallax.inliers > parallax.chance_limit;
    let how = if plane_and_parallax_used {
        "F was rebuilt by plane and parallax and"
    } else {
        "F"
    };
    let m = f_inliers.len();
    let plane = format!(
        "{on_plane} of the {m} F inliers ({:.0} %) lie on one homography (GRIC: H {gric_h:.1}, \
         F {gric_f:.1})",
        100.0 * ratio
    );
    let note = if dominant_plane && determined {
        format!(
            "{plane}; {how} rests on the {} inliers with parallax off that plane (chance would \
             give at most {}) — check them, or use the homography, or add correspondences off \
             the dominant plane",
            parallax.inliers, parallax.chance_limit
        )
    } else if dominant_plane {
        format!(
            "{plane}: the data are explained by a homography; F is not determined by them — use \
             the homography, or add correspondences off the dominant plane"
        )
    } else {
        format!(
            "no dominant plane: GRIC prefers F ({gric_f:.1} < H {gric_h:.1}); {on_plane} of the \
             {m} F inliers lie on the best homography"
        )
    };
    Ok(TwoViewDegeneracy {
        gric_f,
        gric_h,
        homography_inliers,
        homography: h.map(|h| data.homography_to_pixels(&h)),
        dominant_plane,
        parallax_inliers: parallax.inliers,
        parallax_chance_limit: parallax.chance_limit,
        plane_and_parallax_used,
        parallax_gated: 0,
        relief_gated: 0,
        note,
    })
}

/// The `F` inliers with clear parallax off a homography, and the chance level of that count.
#[derive(Debug, Default)]
struct ParallaxSupport {
    inliers: usize,
    chance_limit: usize,
}

/// Random epipoles drawn to measure how often a parallax correspondence fits an
/// `F = [e]× H` by chance.
const CHANCE_EPIPOLES: usize = 100;

/// Count the `F` inliers among the correspondences with clear parallax off `h` (homography
/// error above 4× its threshold — the tail of the plane's own noise has parallax of the order
/// of the noise and fits almost any epipole), and compare with chance: the median, over
/// random epipoles from pairs of those correspondences, of the fraction of the others
/// consistent with `[e]× H` gives `δ`, and the limit is `2 + ` the 0.999-quantile of
/// `Bin(m − 2, δ)`.
fn parallax_support(
    data: &TwoViewData,
    f: &Mat3,
    h: &Mat3,
    h_threshold_sq: f64,
    f_threshold_sq: f64,
    seed: u64,
) -> ParallaxSupport {
    let off: Vec<usize> = (0..data.len())
        .filter(|&k| data.sampson_h(h, k) > 4.0 * h_threshold_sq)
        .collect();
    let inliers = off
        .iter()
        .filter(|&&k| data.sampson_f(f, k) < f_threshold_sq)
        .count();
    let m = off.len();
    let pts: Vec<(Vec3, Vec3)> = off.iter().map(|&k| data.homogeneous(k)).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5041_5241_4c4c_4158);
    let mut fractions = Vec::with_capacity(CHANCE_EPIPOLES);
    // Fewer than three parallax correspondences leave nothing to measure chance with.
    let draws = if m < 3 { 0 } else { CHANCE_EPIPOLES };
    for _ in 0..draws {
        let a = rng.random_range(0..m);
        let b = (a + 1 + rng.random_range(0..m - 1)) % m;
        let Some(fe) = fundamental_from_parallax(h, &pts[a], &pts[b]) else {
            continue;
        };
        let hits = (0..m)
            .filter(|&n| n != a && n != b && data.sampson_f(&fe, off[n]) < f_threshold_sq)
            .count();
        fractions.push(hits as f64 / (m - 2) as f64);
    }
    // Without a measured rate, chance explains all of them.
    fractions.sort_by(f64::total_cmp);
    let chance_limit = fractions.get(fractions.len() / 2).map_or(m, |median| {
        let delta = median.max(1.0 / m as f64);
        2 + binomial_upper_quantile(m - 2, delta, 1e-3, 3.090_232_306_167_813_5)
    });
    ParallaxSupport {
        inliers,
        chance_limit,
    }
}

/// Robust plane homography `x_j ≃ H x_i` from pixel correspondences `xi[k] ↔ xj[k]` with
/// noise `sigma_px` (px per coordinate).
///
/// LO-MSAC over 4-point samples in standardized coordinates (samples with repeated points or
/// inconsistent triangle orientations are skipped), residual the homography Sampson error in
/// pixels over `σ` (threshold `σ √χ²₂(q)`), least squares by the weighted DLT. The
/// outcome's model is `H` in pixels, `x_j ≃ H x_i`, unit Frobenius norm, `H[2][2] > 0`.
///
/// Errors: [`MvgError::InvalidInput`] for mismatched lengths, non-finite coordinates or bad
/// options; [`MvgError::Degenerate`] when all points of an image coincide, there are fewer
/// than 4 correspondences, or no homography is supported by at least `min_inliers` (default 7).
pub fn ransac_homography(
    xi: &[Vec2],
    xj: &[Vec2],
    sigma_px: f64,
    options: &RobustOptions,
) -> Result<RobustOutcome<Mat3>> {
    let data = TwoViewData::new([xi, xj], sigma_px)?;
    let problem = HomographyProblem {
        data: &data,
        indices: (0..data.len()).collect(),
    };
    Ok(lo_msac(&problem, options)?.map_model(|h| data.homography_to_pixels(&h)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::fundamental::fundamental_8point;
    use crate::estimate::residuals::{
        sampson_fundamental_sq, sampson_homography_sq, symmetric_transfer_sq,
    };
    use crate::geom::{Mat34, Vec4};
    use crate::tensor::{fundamental_from_cameras, homography_from_cameras};
    use crate::testing::{same_for_thread_counts, THREAD_COUNTS};
    use nalgebra::{Rotation3, Vector3};

    /// Two 640×480 cameras, `P_i = K [I | 0]`, `P_j = K [R | t]` with a 1-unit baseline.
    fn cameras() -> (Mat34, Mat34) {
        let k = Mat3::new(800.0, 0.0, 320.0, 0.0, 800.0, 240.0, 0.0, 0.0, 1.0);
        let pi = k * Mat34::identity();
        let r = Rotation3::from_euler_angles(0.04, -0.12, 0.02).into_inner();
        let t = Vector3::new(-1.0, 0.1, 0.15);
        let mut rt = Mat34::zeros();
        rt.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
        rt.set_column(3, &t);
        (pi, k * rt)
    }

    /// The plane `z = 7 + 0.2 x − 0.1 y`, as `p · X = 0`.
    const PLANE: [f64; 4] = [-0.2, 0.1, 1.0, -7.0];

    struct Scene {
        xi: Vec<Vec2>,
        xj: Vec<Vec2>,
        /// True for the correspondences that are not gross outliers.
        inlier: Vec<bool>,
        /// True for the inliers on the plane.
        on_plane: Vec<bool>,
        f: Mat3,
        h: Mat3,
        pi: Mat34,
        pj: Mat34,
    }

    fn project(p: &Mat34, x: &Vec4) -> Vec2 {
        let y = p * x;
        Vec2::new(y.x / y.z, y.y / y.z)
    }

    /// The world point seen at pixel `u` of view `i` at depth `z`.
    fn back_project(u: &Vec2, z: f64) -> Vec4 {
        Vec4::new((u.x - 320.0) / 800.0 * z, (u.y - 240.0) / 800.0 * z, z, 1.0)
    }

    /// `n` correspondences, a fraction `outliers` of them gross outliers (both points uniform
    /// in the image, redrawn until their Sampson error under the true F exceeds 8σ), a
    /// fraction `plane` of the rest on [`PLANE`], the others at depths uniform in [4, 12] at
    /// least 1.5 units off the plane; Gaussian noise σ = 1 px on every inlier coordinate.
    fn scene(n: usize, outliers: f64, plane: f64, seed: u64) -> Scene {
        let (pi, pj) = cameras();
        let f = fundamental_from_cameras(&pi, &pj);
        let h = homography_from_cameras(&pi, &pj, &Vec4::from(PLANE));
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let normal = rand_distr::Normal::new(0.0, 1.0).unwrap();
        let n_out = (outliers * n as f64).round() as usize;
        let n_plane = (plane * (n - n_out) as f64).round() as usize;
        let mut sc = Scene {
            xi: vec![],
            xj: vec![],
            inlier: vec![],
            on_plane: vec![],
            f,
            h,
            pi,
            pj,
        };
        let pixel = |rng: &mut ChaCha8Rng| {
            Vec2::new(rng.random_range(0.0..640.0), rng.random_range(0.0..480.0))
        };
        for k in 0..n {
            let u = pixel(&mut rng);
            if k < n - n_out {
                let ray_z = |z: f64| back_project(&u, z);
                // Depth of the plane along the ray: p · X(z) = 0 is linear in z.
                let (p0, p1) = (
                    Vec4::from(PLANE).dot(&ray_z(0.0)),
                    Vec4::from(PLANE).dot(&ray_z(1.0)),
                );
                let z_plane = -p0 / (p1 - p0);
                let on = k < n_plane;
                let z = if on {
                    z_plane
                } else {
                    loop {
                        let z = rng.random_range(4.0..12.0);
                        if (z - z_plane).abs() > 1.5 {
                            break z;
                        }
                    }
                };
                let x = ray_z(z);
                let noise =
                    |rng: &mut ChaCha8Rng| Vec2::new(rng.sample(normal), rng.sample(normal));
                sc.xi.push(project(&pi, &x) + noise(&mut rng));
                sc.xj.push(project(&pj, &x) + noise(&mut rng));
                sc.inlier.push(true);
                sc.on_plane.push(on);
            } else {
                loop {
                    let (a, b) = (u, pixel(&mut rng));
                    let gross = sampson_fundamental_sq(&f, &a, &b) > 64.0;
                    if gross {
                        sc.xi.push(a);
                        sc.xj.push(b);
                        break;
                    }
                }
                sc.inlier.push(false);
                sc.on_plane.push(false);
            }
        }
        // Shuffle so that the kinds are interleaved.
        let mut perm: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            perm.swap(i, rng.random_range(0..=i));
        }
        sc.xi = perm.iter().map(|&i| sc.xi[i]).collect();
        sc.xj = perm.iter().map(|&i| sc.xj[i]).collect();
        sc.inlier = perm.iter().map(|&i| sc.inlier[i]).collect();
        sc.on_plane = perm.iter().map(|&i| sc.on_plane[i]).collect();
        sc
    }

    fn precision_recall(mask: &[bool], labels: &[bool]) -> (f64, f64) {
        let tp = mask.iter().zip(labels).filter(|(m, l)| **m && **l).count() as f64;
        let found = mask.iter().filter(|m| **m).count() as f64;
        let truth = labels.iter().filter(|l| **l).count() as f64;
        (tp / found, tp / truth)
    }

    /// RMS of the Sampson distance (px) of the correspondences selected by `which`.
    fn sampson_rms(f: &Mat3, sc: &Scene, which: &[bool]) -> f64 {
        let chosen: Vec<f64> = (0..sc.xi.len())
            .filter(|&k| which[k])
            .map(|k| sampson_fundamental_sq(f, &sc.xi[k], &sc.xj[k]))
            .collect();
        (chosen.iter().sum::<f64>() / chosen.len() as f64).sqrt()
    }

    /// RMS Sampson distance (px) of noise-free correspondences of fresh points in general
    /// position: how well `f` represents the true epipolar geometry away from the data.
    fn generalization_rms(f: &Mat3, sc: &Scene) -> f64 {
        let mut rng = ChaCha8Rng::seed_from_u64(999);
        let mut s = 0.0;
        for _ in 0..200 {
            let u = Vec2::new(rng.random_range(0.0..640.0), rng.random_range(0.0..480.0));
            let x = back_project(&u, rng.random_range(4.0..12.0));
            s += sampson_fundamental_sq(f, &project(&sc.pi, &x), &project(&sc.pj, &x));
        }
        (s / 200.0).sqrt()
    }

    #[test]
    fn pixel_metric_residuals_match_the_pixel_sampson_errors() {
        let sc = scene(50, 0.2, 0.3, 1);
        let data = TwoViewData::new([&sc.xi, &sc.xj], 2.0).unwrap();
        // Standardized models of the true F and H.
        let f_std = data.t[1].t_inv.transpose() * sc.f * data.t[0].t_inv;
        let h_std = data.t[1].t * sc.h * data.t[0].t_inv;
        assert!(
            crate::geom::projective_distance(
                data.fundamental_to_pixels(&f_std).as_slice(),
                normalize_fundamental(&sc.f).as_slice()
            ) < 1e-12
        );
        for k in 0..sc.xi.len() {
            let f_px = sampson_fundamental_sq(&sc.f, &sc.xi[k], &sc.xj[k]) / 4.0;
            let h_px = sampson_homography_sq(&sc.h, &sc.xi[k], &sc.xj[k]) / 4.0;
            assert!(
                (data.sampson_f(&f_std, k) - f_px).abs() <= 1e-9 * f_px.max(1.0),
                "F {k}"
            );
            assert!(
                (data.sampson_h(&h_std, k) - h_px).abs() <= 1e-9 * h_px.max(1.0),
                "H {k}"
            );
        }
    }

    #[test]
    fn fundamental_with_30_and_50_percent_outliers() {
        // About 1000 true inliers each: with the χ²₁(0.99) threshold ~1 % of them are missed,
        // so recall ≥ 0.98 leaves a margin of ~3 standard deviations of the miss count.
        for (outliers, n, seed) in [(0.3, 1400, 2u64), (0.5, 2000, 3)] {
            let sc = scene(n, outliers, 0.0, seed);
            let out = ransac_fundamental(&sc.xi, &sc.xj, 1.0, &RobustFundamentalOptions::default())
                .unwrap();
            let (precision, recall) = precision_recall(&out.outcome.inliers, &sc.inlier);
            assert!(
                precision >= 0.98 && recall >= 0.98,
                "{outliers}: p {precision} r {recall}"
            );
            // Compared with the outlier-free normalized 8-point fit on the true inliers.
            let (ai, aj): (Vec<Vec2>, Vec<Vec2>) = (0..sc.xi.len())
                .filter(|&k| sc.inlier[k])
                .map(|k| (sc.xi[k], sc.xj[k]))
                .unzip();
            let reference = fundamental_8point(&ai, &aj).unwrap();
            let rms = sampson_rms(&out.f, &sc, &sc.inlier);
            let rms_ref = sampson_rms(&reference, &sc, &sc.inlier);
            assert!(
                rms <= 1.03 * rms_ref,
                "{outliers}: RMS {rms} vs 8-point {rms_ref}"
            );
            // σ = 1 px per coordinate: the Sampson distance of an inlier has RMS ≈ 1.
            assert!((0.85..1.15).contains(&rms), "{rms}");
            assert!(generalization_rms(&out.f, &sc) < 0.5);
            assert_eq!(out.f, out.outcome.model);
            assert!(!out.degeneracy.dominant_plane, "{}", out.degeneracy.note);
            assert!(out.degeneracy.gric_f < out.degeneracy.gric_h);
            assert!(out.f.determinant().abs() < 1e-12);
        }
    }

    #[test]
    fn fundamental_does_not_depend_on_the_pixel_frame() {
        let sc = scene(300, 0.3, 0.0, 4);
        let base =
            ransac_fundamental(&sc.xi, &sc.xj, 1.0, &RobustFundamentalOptions::default()).unwrap();
        // Scale both images by 3 and shift them; σ scales with the pixels.
        let (s, di, dj) = (3.0, Vec2::new(-500.0, 70.0), Vec2::new(1000.0, -20.0));
        let xi: Vec<Vec2> = sc.xi.iter().map(|p| p * s + di).collect();
        let xj: Vec<Vec2> = sc.xj.iter().map(|p| p * s + dj).collect();
        let moved =
            ransac_fundamental(&xi, &xj, 3.0, &RobustFundamentalOptions::default()).unwrap();
        assert_eq!(base.outcome.inliers, moved.outcome.inliers);
        let ti = crate::standardize::ImageTransform::scale_about(s, -di / s);
        let tj = crate::standardize::ImageTransform::scale_about(s, -dj / s);
        let back = tj.t.transpose() * moved.f * ti.t;
        assert!(crate::geom::projective_distance(back.as_slice(), base.f.as_slice()) < 1e-6);
    }

    #[test]
    fn dominant_plane_is_flagged_and_parallax_fixes_f() {
        let sc = scene(600, 0.2, 0.95, 5);
        let out =
            ransac_fundamental(&sc.xi, &sc.xj, 1.0, &RobustFundamentalOptions::default()).unwrap();
        let d = &out.degeneracy;
        assert!(d.dominant_plane, "{}", d.note);
        assert!(d.note.contains("off"), "{}", d.note);
        let (precision, recall) = precision_recall(&out.outcome.inliers, &sc.inlier);
        assert!(
            precision >= 0.98 && recall >= 0.98,
            "p {precision} r {recall}"
        );
        // The off-plane inliers are found, and F holds for points off the plane.
        let off: Vec<bool> = (0..sc.xi.len())
            .map(|k| sc.inlier[k] && !sc.on_plane[k])
            .collect();
        let found_off = (0..off.len())
            .filter(|&k| off[k] && out.outcome.inliers[k])
            .count();
        assert!(found_off + 1 >= off.iter().filter(|o| **o).count());
        let g = generalization_rms(&out.f, &sc);
        assert!(g < 2.0, "F off the plane: {g} px ({})", d.note);
        assert!(d.plane_and_parallax_used && out.outcome.repaired_samples >= 1);
        assert!(d.parallax_inliers > d.parallax_chance_limit, "{}", d.note);
        let h = d.homography.unwrap();
        assert!(
            crate::geom::projective_distance(h.as_slice(), normalize_homography(&sc.h).as_slice())
                < 1e-2
        );
    }

    #[test]
    fn pure_plane_is_flagged() {
        let sc = scene(300, 0.2, 1.0, 6);
        let out =
            ransac_fundamental(&sc.xi, &sc.xj, 1.0, &RobustFundamentalOptions::default()).unwrap();
        let d = &out.degeneracy;
        assert!(d.dominant_plane && d.gric_h < d.gric_f, "{}", d.note);
        assert!(d.note.contains("F is not determined"), "{}", d.note);
        assert!(d.parallax_inliers <= d.parallax_chance_limit, "{}", d.note);
        assert!(d.homography_inliers >= 230, "{}", d.homography_inliers);
    }

    #[test]
    fn homography_with_outliers() {
        let sc = scene(400, 0.4, 1.0, 7);
        let out = ransac_homography(&sc.xi, &sc.xj, 1.0, &RobustOptions::default()).unwrap();
        let (precision, recall) = precision_recall(&out.inliers, &sc.inlier);
        assert!(
            precision >= 0.98 && recall >= 0.98,
            "p {precision} r {recall}"
        );
        // Noise-free plane points transfer to within a fraction of a pixel.
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut s = 0.0;
        for _ in 0..100 {
            let u = Vec2::new(rng.random_range(0.0..640.0), rng.random_range(0.0..480.0));
            let y = sc.h * hom(&u);
            s += symmetric_transfer_sq(&out.model, &u, &Vec2::new(y.x / y.z, y.y / y.z));
        }
        let rms = (s / 100.0).sqrt();
        // ~240 inliers at σ = 1 px: the estimation error of an 8-parameter fit is about
        // σ √(8 / 480) ≈ 0.13 px per coordinate, summed over both transfer directions and
        // larger towards the image corners.
        assert!(rms < 0.8, "transfer RMS {rms}");
        assert!(out.model[(2, 2)] > 0.0 && (out.model.norm() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn bad_input_is_refused() {
        let sc = scene(20, 0.0, 0.0, 8);
        let opts = RobustFundamentalOptions::default();
        assert!(!ransac_fundamental(&sc.xi, &sc.xj[..19], 1.0, &opts)
            .unwrap_err()
            .is_degenerate());
        let mut bad = sc.xi.clone();
        bad[3].x = f64::NAN;
        assert!(!ransac_homography(&bad, &sc.xj, 1.0, &opts.search)
            .unwrap_err()
            .is_degenerate());
        let err = ransac_fundamental(&sc.xi[..6], &sc.xj[..6], 1.0, &opts).unwrap_err();
        assert!(
            err.is_degenerate() && err.to_string().contains("fewer than the 7"),
            "{err}"
        );
        let same = vec![Vec2::new(3.0, 4.0); 20];
        assert!(ransac_fundamental(&same, &sc.xj, 1.0, &opts)
            .unwrap_err()
            .is_degenerate());
        // Unrelated random points: no F has support beyond chance at a tight threshold.
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let rand_pts = |rng: &mut ChaCha8Rng| -> Vec<Vec2> {
            (0..40)
                .map(|_| Vec2::new(rng.random_range(0.0..640.0), rng.random_range(0.0..480.0)))
                .collect()
        };
        let (a, b) = (rand_pts(&mut rng), rand_pts(&mut rng));
        let err = ransac_fundamental(&a, &b, 0.01, &opts).unwrap_err();
        assert!(
            err.to_string()
                .contains("no fundamental matrix is supported by more than"),
            "{err}"
        );
        assert!(err.to_string().contains("of 40 correspondences"), "{err}");
    }

    #[test]
    fn fundamental_is_reproducible_and_thread_count_independent() {
        let sc = scene(400, 0.4, 0.0, 11);
        let opts = RobustFundamentalOptions {
            search: RobustOptions {
                seed: 5,
                ..RobustOptions::default()
            },
            ..RobustFundamentalOptions::default()
        };
        let one = same_for_thread_counts(&THREAD_COUNTS, || {
            ransac_fundamental(&sc.xi, &sc.xj, 1.0, &opts).unwrap()
        });
        assert!(one.outcome.trials > 64, "want several batches");
        let again = ransac_fundamental(&sc.xi, &sc.xj, 1.0, &opts).unwrap();
        assert_eq!(one, again);
    }
}
