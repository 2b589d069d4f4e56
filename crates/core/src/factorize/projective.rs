//! Projective factorization of complete point tracks, end to end (Sturm–Triggs, ECCV'96 §3.3).
//!
//! 1. Standardize each image (`x' = T_i x`; Hartley by default, Triggs' unit box as an option).
//! 2. Estimate the fundamental matrices of the chained view pairs (normalized 8-point with
//!    rank-2 projection by default) and their epipoles.
//! 3. Chain the projective depths `λ_ip` through the views ([`super::depths`]); or start from
//!    the affine depths `λ = 1` without any fundamental matrix.
//! 4. Build `W = [λ_ip x'_ip]`, balance it ([`super::balance`]).
//! 5. Factorize `W ≈ P X` at rank 4 ([`super::rank4`]).
//! 6. Optionally iterate: re-read the depths from the factorization, `λ_ip = x'ᵀ(P_i X_p)/‖x'‖²`
//!    (the component of the reprojection along the measured ray), rebalance, refactorize,
//!    keeping the iterate with the smallest image reprojection error.
//! 7. Un-standardize, `P_i ← T_i⁻¹ P_i`, and orient the result (below).
//!
//! The result is a projective reconstruction in the input's pixel frame: `λ (u, v, 1)ᵀ = P_i X_p`
//! up to a common 4×4 homography. Each `P_i` has unit Frobenius norm and each `X_p` unit norm;
//! signs are chosen so that the projective depths `(P_i X_p)_3` are positive for most
//! observations (first each point against the cameras, then each camera against the points).

use super::balance::{BalanceOptions, Balancing};
use super::depths::ChainPolicy;
use super::iterate::{iterate_factorization, IterateOptions, StopReason};
use super::joint::{recover_checked_depths, DepthOptions};
use super::observations::{check_at_infinity, track_shape};
use super::pairs::{PairEstimation, PairEstimator, PairViews};
use super::rank4::Rank4Method;
use super::tree::TreeOptions;
use crate::error::{MvgError, Result};
use crate::geom::{Mat34, Vec2, Vec3, Vec4};
use crate::linalg::product;
use crate::standardize::{standardize_views, Standardization};
use crate::tracks::Tracks;
use faer::Mat;

/// Where the projective depths start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DepthStart {
    /// Chained from fundamental matrices and epipoles (the papers' method).
    #[default]
    Chain,
    /// `λ_ip = 1` (the affine depths), with no fundamental matrix; needs iterations.
    Affine,
}

impl DepthStart {
    /// `"chain"` or `"affine"`.
    pub fn as_str(&self) -> &'static str {
        match self {
            DepthStart::Chain => "chain",
            DepthStart::Affine => "affine",
        }
    }
}

/// Options of [`factorize`]. The defaults are the ECCV'96 algorithm: Hartley standardization,
/// serial chain of 8-point fundamental matrices, balancing of `W`, one factorization.
#[derive(Debug, Clone, PartialEq)]
pub struct FactorizeOptions {
    /// Per-image standardization (default Hartley; `None` for the papers' ablation).
    pub standardization: Standardization,
    /// How the views are chained for depth recovery (default serial).
    pub chain: ChainPolicy,
    /// Estimator of each chained fundamental matrix (default the normalized 8-point, as in
    /// the papers).
    pub pair: PairEstimator,
    /// Candidate pairs of the spanning tree and of the joint solve.
    pub tree: TreeOptions,
    /// Re-solve the depths jointly from all candidate pairs, with scale-consistent links
    /// ([`super::joint`]); default off.
    pub joint: bool,
    /// Image noise σ in px, for the optimal and robust pair estimators.
    pub sigma_px: f64,
    /// Seed of the robust pair estimator.
    pub seed: u64,
    /// Where the depths start (default [`DepthStart::Chain`]).
    pub start: DepthStart,
    /// Balancing of `W` before each factorization (default [`Balancing::Measurement`]).
    pub balancing: Balancing,
    /// Stopping rule of the balancing.
    pub balance: BalanceOptions,
    /// The rank-4 method (default automatic by size).
    pub rank4: Rank4Method,
    /// Refinement iterations after the first factorization (0 = one-shot, the default).
    pub iterations: usize,
    /// Stop iterating when the mean reprojection error changes by less than this fraction.
    pub tolerance: f64,
}

impl FactorizeOptions {
    /// The depth recovery these options ask for: their chain, candidate pairs and joint solve.
    pub(crate) fn depth_options(&self) -> DepthOptions {
        DepthOptions {
            policy: self.chain,
            tree: self.tree,
            joint: self.joint,
            ..DepthOptions::default()
        }
    }
}

impl Default for FactorizeOptions {
    fn default() -> Self {
        FactorizeOptions {
            standardization: Standardization::Hartley,
            chain: ChainPolicy::Serial,
            pair: PairEstimator::EightPoint,
            tree: TreeOptions::default(),
            joint: false,
            sigma_px: 1.0,
            seed: 0,
            start: DepthStart::Chain,
            balancing: Balancing::Measurement,
            balance: BalanceOptions::default(),
            rank4: Rank4Method::Auto,
            iterations: 0,
            tolerance: 1e-6,
        }
    }
}

/// Option values given by name, as the CLI and Python take them; [`FactorizeNames::resolve`]
/// turns them into [`FactorizeOptions`] with one error per bad name.
#[derive(Debug, Clone, PartialEq)]
pub struct FactorizeNames<'a> {
    /// `hartley`, `unit_box` or `none`.
    pub standardization: &'a str,
    /// `serial`, `parallel` or `tree`.
    pub chain: &'a str,
    /// The key view of the parallel chain.
    pub key: usize,
    /// `chain` or `affine`.
    pub start: &'a str,
    /// `measurement`, `depths` or `none`.
    pub balancing: &'a str,
    /// `auto`, `svd` or `subspace`.
    pub rank4: &'a str,
    /// `8point`, `optimal` or `robust`.
    pub pair: &'a str,
}

impl Default for FactorizeNames<'_> {
    fn default() -> Self {
        FactorizeNames {
            standardization: "hartley",
            chain: "serial",
            key: 0,
            start: "chain",
            balancing: "measurement",
            rank4: "auto",
            pair: "8point",
        }
    }
}

impl FactorizeNames<'_> {
    /// Set the named fields of `opts`; an unknown name is an invalid-input error naming the
    /// option and the accepted values.
    pub fn resolve(&self, opts: &mut FactorizeOptions) -> Result<()> {
        let bad = |what: &str, got: &str, accepted: &str| {
            MvgError::argument(
                what,
                format!("unknown value {got:?}; use one of {accepted}"),
            )
        };
        opts.standardization = match self.standardization.to_ascii_lowercase().as_str() {
            "hartley" => Standardization::Hartley,
            "unit_box" => Standardization::TriggsUnitBox,
            "none" => Standardization::None,
            other => return Err(bad("standardization", other, "hartley, unit_box, none")),
        };
        opts.chain = match self.chain.to_ascii_lowercase().as_str() {
            "serial" => ChainPolicy::Serial,
            "parallel" => ChainPolicy::Parallel { key: self.key },
            "tree" => ChainPolicy::SpanningTree,
            other => return Err(bad("chain", other, "serial, parallel, tree")),
        };
        opts.start = match self.start.to_ascii_lowercase().as_str() {
            "chain" => DepthStart::Chain,
            "affine" => DepthStart::Affine,
            other => return Err(bad("start", other, "chain, affine")),
        };
        opts.balancing = Balancing::parse(self.balancing)
            .ok_or_else(|| bad("balancing", self.balancing, "measurement, depths, none"))?;
        opts.pair = PairEstimator::parse(&self.pair.to_ascii_lowercase())
            .ok_or_else(|| bad("pair_method", self.pair, "8point, optimal, robust"))?;
        opts.rank4 = match self.rank4.to_ascii_lowercase().as_str() {
            "auto" => Rank4Method::Auto,
            "svd" => Rank4Method::Svd,
            "subspace" => Rank4Method::subspace_default(),
            other => return Err(bad("rank4", other, "auto, svd, subspace")),
        };
        Ok(())
    }
}

/// σ4/σ5 below which `W` is reported as far from rank 4 (inconsistent depths).
pub const RANK_GAP_WARNING: f64 = 10.0;

/// Diagnostics of one factorization.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FactorizeInfo {
    /// Number of views `m`.
    pub views: usize,
    /// Number of points `n`.
    pub points: usize,
    /// The standardization applied.
    pub standardization: &'static str,
    /// The depth start (`chain` or `affine`).
    pub start: &'static str,
    /// The chain policy (`serial`, `parallel`, `tree`), when the depths were chained.
    pub chain: Option<&'static str>,
    /// The chained view pairs `(parent, child)`.
    pub links: Vec<(usize, usize)>,
    /// Height of the link tree (1 for a parallel chain, `m − 1` for a serial one).
    pub tree_height: Option<usize>,
    /// Links used by the joint depth solve (0 without it).
    pub joint_links: usize,
    /// Depth transfers with the point at the child's epipole.
    pub ill_conditioned_transfers: usize,
    /// The balancing scheme.
    pub balancing: &'static str,
    /// `svd` or `subspace`.
    pub rank4_method: &'static str,
    /// `σ1/σ4` of the final `W`.
    pub conditioning: f64,
    /// `σ4/σ5` of the final `W` (`+∞` serialized as `null`).
    pub rank_gap: f64,
    /// `‖W − P X‖_F / ‖W‖_F` of the final balanced `W`.
    pub relative_residual: f64,
    /// Factorizations run (at most 1 + the refinement iterations).
    pub factorizations: usize,
    /// The factorization kept (1-based): the one with the smallest image RMS error.
    pub best_factorization: usize,
    /// Why the iteration stopped (`MaxIterations` for a one-shot factorization).
    pub stop: StopReason,
    /// Mean image reprojection error after each factorization (px).
    pub history_px: Vec<f64>,
    /// Mean Euclidean distance between each measured point and its reprojection (px): the
    /// Sturm–Triggs "2D error".
    pub mean_error_px: f64,
    /// `sqrt(E / 2V)` (px), E the sum of squared residuals, V the observations.
    pub normalized_cost_px: f64,
    /// `sqrt(E / V)` (px).
    pub rms_point_px: f64,
    /// Observations with a negative projective depth after orientation.
    pub negative_depths: usize,
    /// What to be wary of (far from rank 4, ill-conditioned transfers, …).
    pub warnings: Vec<String>,
}

/// A projective reconstruction from factorization.
#[derive(Debug, Clone)]
pub struct Factorization {
    /// Cameras `P_i` (pixels), unit Frobenius norm.
    pub cameras: Vec<Mat34>,
    /// Points `X_p`, unit norm.
    pub points: Vec<Vec4>,
    /// The projective depths `λ_ip = (P_i X_p)_3` of the returned cameras and points.
    pub depths: Mat<f64>,
    /// Diagnostics.
    pub info: FactorizeInfo,
}

/// Projective factorization of complete tracks: `tracks` must be seen in every view.
///
/// Errors: a missing observation (invalid input naming the view and track; incomplete tracks
/// need the missing-data factorization) and the errors of [`factorize`].
pub fn factorize_tracks(tracks: &Tracks, opts: &FactorizeOptions) -> Result<Factorization> {
    factorize(&tracks.complete_views()?, opts)
}

/// Projective factorization of `x[i][p]`, the pixel observation of point `p` in view `i`
/// (`m ≥ 2` views, the same `n` points in each), as described in the module documentation.
///
/// Errors: fewer than 2 views, ragged or non-finite points, a point at infinity once
/// standardized (so far out that `|w| ≤ 10⁻¹⁴ ‖T x‖`), fewer than 8 points for the chain
/// start (6 for the affine start), a bad option (invalid input); degenerate images (all
/// points coincide), a failed pair estimate, or a measurement matrix of rank below 4
/// (degenerate). Weak results (σ4/σ5 below [`RANK_GAP_WARNING`], transfers at an epipole,
/// negative depths) are flagged in `info.warnings`.
///
/// Threads: the passes run on rayon's current pool; the result does not depend on the number
/// of threads.
///
/// A seeded circular sequence with Gaussian noise: the iterated factorization's residual is
/// close to the floor `σ √(1 − d/2V)` of a maximum-likelihood reconstruction with
/// `d = 11m + 3n − 15` parameters (Sturm & Triggs, ECCV'96, §4).
///
/// ```
/// use mvg::factorize::{factorize, FactorizeOptions};
/// use mvg::metrics::{
///     ml_residual_floor, projective_dof, projective_measurements, reprojection_stats_of,
/// };
/// use mvg::synth::{generate, Noise, Protocol, SynthOptions};
///
/// let (views, points, sigma) = (8, 60, 1.0);
/// let opts = SynthOptions::seeded(3)
///     .with_views(views)
///     .with_points(points)
///     .with_noise(Noise::Gaussian { sigma });
/// let scene = generate(Protocol::Circular, &opts).unwrap();
/// let x = scene.tracks.complete_views().unwrap();
///
/// let fact = factorize(&x, &FactorizeOptions::default()).unwrap();
/// assert_eq!(fact.cameras.len(), views);
///
/// let cams: Vec<_> = fact.cameras.iter().copied().map(Some).collect();
/// let pts: Vec<_> = fact.points.iter().copied().map(Some).collect();
/// let stats = reprojection_stats_of(&cams, &pts, &scene.tracks).unwrap();
/// let floor = ml_residual_floor(
///     sigma,
///     projective_dof(views, points),
///     projective_measurements(stats.observations),
/// );
/// let ratio = stats.normalized_cost_px / floor;
/// assert!(ratio > 0.9 && ratio < 1.1, "cost {ratio} × the ML floor");
/// ```
pub fn factorize(x: &[Vec<Vec2>], opts: &FactorizeOptions) -> Result<Factorization> {
    let m = x.len();
    check_shape(x, opts)?;
    let n = x[0].len();
    // `T x`, or `T x / ‖T x‖` for Triggs' scheme, which the iteration factorizes; the depth
    // chain uses `T x` (third coordinate 1).
    let standardized = standardize_views(x, opts.standardization)?;
    let (xs, transforms) = (&standardized.x, &standardized.transforms);
    check_options(opts)?;
    let unit = opts.standardization == Standardization::TriggsUnitBox;
    let plain: Vec<Vec<Vec3>> = if unit {
        xs.iter()
            .map(|v| v.iter().map(|y| y / y.z).collect())
            .collect()
    } else {
        Vec::new()
    };
    let plain = if unit { &plain } else { xs };
    check_at_infinity(plain, Some(transforms))?;

    let mut warnings = Vec::new();
    let (mut tree_height, mut joint_links) = (None, 0);
    let (depths, links, ill) = match opts.start {
        DepthStart::Affine => (Mat::ones(m, n), Vec::new(), 0),
        DepthStart::Chain => {
            let est = PairEstimation::new(opts.pair, opts.sigma_px, opts.seed);
            let depth_opts = opts.depth_options();
            // The 8-point fits work in Hartley frames, the factorization's own by default.
            let views = if opts.standardization == Standardization::Hartley {
                PairViews::with_hartley(x, &standardized)
            } else {
                PairViews::new(x)?
            };
            let rec = recover_checked_depths(&views, plain, transforms, &depth_opts, &est)?;
            let mut d = rec.chain.depths;
            if unit {
                // λ T x = (λ ‖T x‖) (T x / ‖T x‖).
                for (i, view) in plain.iter().enumerate() {
                    for (p, v) in view.iter().enumerate() {
                        d[(i, p)] *= v.norm();
                    }
                }
            }
            tree_height = Some(rec.plan.height);
            joint_links = rec.joint_links;
            let links = rec.plan.links.iter().map(|l| (l.parent, l.child)).collect();
            (d, links, rec.chain.ill_conditioned)
        }
    };
    if ill > 0 {
        warnings.push(format!(
            "{ill} depth transfers had the point at an epipole (points near the baseline): their depths are unreliable"
        ));
    }

    // One factorization is the first iterate; more re-read the depths from it. The iteration
    // keeps the iterate with the smallest image error (in pixels) and guards against the
    // collapsing false solutions of the Sturm–Triggs iteration.
    let iter_opts = IterateOptions {
        balancing: opts.balancing,
        balance: opts.balance,
        rank4: opts.rank4,
        max_iterations: 1 + opts.iterations,
        tolerance: opts.tolerance,
        ..IterateOptions::default()
    };
    let it = iterate_factorization(xs, &depths, Some(transforms), &iter_opts)?;
    warnings.extend(it.warnings.iter().cloned());
    let best = it
        .history
        .iter()
        .find(|c| c.iteration == it.best_iteration)
        .or(it.history.last())
        .ok_or_else(|| MvgError::degenerate("no factorization was run", "check the input"))?;
    let cams = it.cameras_in_pixels(transforms)?;
    let (cameras, points, depths) = orient(cams, it.x.clone());
    // Normalizing and orienting cameras and points leaves their projections as they were.
    let stats = (
        it.reprojection.mean,
        it.reprojection.rms / std::f64::consts::SQRT_2,
        it.reprojection.rms,
    );
    let negative = (0..n)
        .map(|p| depths.col_as_slice(p).iter().filter(|d| **d < 0.0).count())
        .sum();
    let rank_gap = it.rank_gap;
    if rank_gap < RANK_GAP_WARNING {
        warnings.push(format!(
            "the measurement matrix is far from rank 4 (σ4/σ5 = {rank_gap:.3}): the projective depths are inconsistent — typical of forward motion or points near the baseline; try another chain, iterations, or bundle adjustment"
        ));
    }
    if negative > 0 {
        warnings.push(format!(
            "{negative} of {} observations have a negative projective depth",
            m * n
        ));
    }
    let info = FactorizeInfo {
        views: m,
        points: n,
        standardization: match opts.standardization {
            Standardization::None => "none",
            Standardization::Hartley => "hartley",
            Standardization::TriggsUnitBox => "unit_box",
        },
        start: opts.start.as_str(),
        chain: (opts.start == DepthStart::Chain).then(|| opts.chain.as_str()),
        links,
        tree_height,
        joint_links,
        ill_conditioned_transfers: ill,
        balancing: opts.balancing.as_str(),
        rank4_method: match opts.rank4.resolve(3 * m, n) {
            Rank4Method::Subspace { .. } => "subspace",
            _ => "svd",
        },
        conditioning: it.conditioning,
        rank_gap,
        relative_residual: best.algebraic,
        factorizations: it.iterations,
        best_factorization: it.best_iteration,
        stop: it.stop,
        history_px: it.history.iter().map(|c| c.reprojection.mean).collect(),
        mean_error_px: stats.0,
        normalized_cost_px: stats.1,
        rms_point_px: stats.2,
        negative_depths: negative,
        warnings,
    };
    Ok(Factorization {
        cameras,
        points,
        depths,
        info,
    })
}

/// Checks the view and point counts of `x` (invalid input: fewer than 2 views, ragged views,
/// or fewer points than the start needs).
fn check_shape(x: &[Vec<Vec2>], opts: &FactorizeOptions) -> Result<()> {
    // The chain needs the 8-point F's; the iteration itself needs at least 6 points.
    let min = if opts.start == DepthStart::Chain {
        8
    } else {
        6
    };
    let what = format!("factorization from the {} start", opts.start.as_str());
    track_shape(x, 2, min, &what).map(|_| ())
}

/// The numeric options (invalid input: a tolerance or σ out of range).
fn check_options(opts: &FactorizeOptions) -> Result<()> {
    if !(opts.tolerance.is_finite() && opts.tolerance >= 0.0) {
        return Err(MvgError::argument(
            "tolerance",
            format!("must be finite and ≥ 0, got {}", opts.tolerance),
        ));
    }
    if !(opts.sigma_px.is_finite() && opts.sigma_px > 0.0) {
        return Err(MvgError::argument(
            "sigma",
            format!("must be finite and > 0, got {}", opts.sigma_px),
        ));
    }
    Ok(())
}

/// Unit norms and the sign convention of the module documentation: each point, then each
/// camera, takes the sign that gives most of its depths `(P_i)_3 · X_p` positive. Returns the
/// cameras, the points and their depths (`m × n`, one product of the cameras' third rows with
/// the points; a change of sign is exact, so they stay that product of the returned factors).
fn orient(mut cams: Vec<Mat34>, mut pts: Vec<Vec4>) -> (Vec<Mat34>, Vec<Vec4>, Mat<f64>) {
    let (m, n) = (cams.len(), pts.len());
    cams.iter_mut().for_each(|p| *p /= p.norm());
    pts.iter_mut().for_each(|x| *x /= x.norm());
    let third = Mat::from_fn(m, 4, |i, c| cams[i][(2, c)]);
    let homogeneous = Mat::from_fn(4, n, |a, p| pts[p][a]);
    let mut depths = product(third.as_ref(), homogeneous.as_ref());
    // Each point's sign, then the count of positive depths of each camera over the points.
    let mut positive = vec![0usize; m];
    for (p, x) in pts.iter_mut().enumerate() {
        let col = depths.col_as_slice_mut(p);
        if 2 * col.iter().filter(|d| **d > 0.0).count() < m {
            *x = -*x;
            col.iter_mut().for_each(|d| *d = -*d);
        }
        for (c, d) in positive.iter_mut().zip(col.iter()) {
            *c += usize::from(*d > 0.0);
        }
    }
    let signs: Vec<f64> = positive
        .iter()
        .map(|&c| if 2 * c < n { -1.0 } else { 1.0 })
        .collect();
    cams.iter_mut().zip(&signs).for_each(|(p, s)| *p *= *s);
    for p in 0..n {
        let col = depths.col_as_slice_mut(p);
        col.iter_mut().zip(&signs).for_each(|(d, s)| *d *= s);
    }
    (cams, pts, depths)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::{align_projective, transform_point};
    use crate::metrics::{ml_residual_floor, projective_dof, projective_measurements};
    use crate::synth::{sturm_triggs, Motion, Noise, SynthOptions};
    use crate::testing::{assert_per_trial, median, same_for_thread_counts, THREAD_COUNTS};

    fn scene(motion: Motion, views: usize, sigma: f64, seed: u64) -> crate::synth::Scene {
        let noise = if sigma > 0.0 {
            Noise::Gaussian { sigma }
        } else {
            Noise::None
        };
        sturm_triggs(
            motion,
            &SynthOptions::seeded(seed)
                .with_views(views)
                .with_noise(noise),
        )
        .unwrap()
    }

    fn observations(s: &crate::synth::Scene) -> Vec<Vec<Vec2>> {
        let t = &s.tracks;
        (0..t.views())
            .map(|i| (0..t.tracks()).map(|p| t.get(i, p).unwrap()).collect())
            .collect()
    }

    /// Cameras and points flipped at the input come out with most depths positive, the
    /// depths are `(P_i)_3 · X_p` of the output to rounding, and the output is the input up
    /// to scale and sign.
    #[test]
    fn orientation_flips_cameras_and_points_to_positive_depths() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(6);
        let (m, n) = (5usize, 700usize);
        let cams: Vec<Mat34> = (0..m)
            .map(|i| {
                let mut c = Mat34::from_fn(|_, _| rng.random_range(-1.0..1.0));
                c[(2, 3)] = 4.0;
                if i == 1 || i == 3 {
                    c = -c;
                }
                c
            })
            .collect();
        let pts: Vec<Vec4> = (0..n)
            .map(|p| {
                let mut v = Vec4::from_fn(|_, _| rng.random_range(-0.5..0.5));
                v.w = if p % 3 == 0 { -2.0 } else { 2.0 };
                v
            })
            .collect();
        let (oc, op, d) = orient(cams.clone(), pts.clone());
        for (i, c) in oc.iter().enumerate() {
            let want = cams[i] / cams[i].norm() * if i == 1 || i == 3 { -1.0 } else { 1.0 };
            assert_eq!(*c, want, "camera {i}");
            for (p, x) in op.iter().enumerate() {
                let depth = c.row(2).transpose().dot(x);
                assert!((d[(i, p)] - depth).abs() <= 1e-15, "({i}, {p})");
                assert!(d[(i, p)] > 0.0, "({i}, {p})");
            }
        }
        for (p, x) in op.iter().enumerate() {
            let want = pts[p] / pts[p].norm() * if p % 3 == 0 { -1.0 } else { 1.0 };
            assert_eq!(*x, want, "point {p}");
        }
    }

    /// 3D error in % of the sphere diameter after a projective alignment to the truth.
    fn error_3d(f: &Factorization, s: &crate::synth::Scene) -> f64 {
        let truth: Vec<_> = s.points.clone();
        let h = align_projective(&f.points, &truth).unwrap();
        let rms = (f
            .points
            .iter()
            .zip(&truth)
            .map(|(x, t)| (transform_point(&h, x).unwrap() - t).norm_squared())
            .sum::<f64>()
            / truth.len() as f64)
            .sqrt();
        100.0 * rms / (2.0 * crate::synth::protocol_b::SPHERE_RADIUS)
    }

    #[test]
    fn noise_free_scenes_are_reconstructed_exactly() {
        for motion in [Motion::Lateral, Motion::Circular, Motion::Toward] {
            for chain in [ChainPolicy::Serial, ChainPolicy::Parallel { key: 4 }] {
                let s = scene(motion, 10, 0.0, 3);
                let opts = FactorizeOptions {
                    chain,
                    ..FactorizeOptions::default()
                };
                let f = factorize_tracks(&s.tracks, &opts).unwrap();
                assert!(
                    f.info.mean_error_px < 1e-6,
                    "{motion:?} {chain:?}: {}",
                    f.info.mean_error_px
                );
                assert!(f.info.rank_gap > 1e6, "{motion:?}: {}", f.info.rank_gap);
                assert_eq!(f.info.negative_depths, 0, "{motion:?}");
                assert!(error_3d(&f, &s) < 1e-6, "{motion:?}: {}", error_3d(&f, &s));
                for p in &f.cameras {
                    assert!((p.norm() - 1.0).abs() < 1e-12);
                }
            }
        }
    }

    /// Protocol B (10 views, 50 points, σ = 1 px) over 50 seeds per motion. Lateral and
    /// circular motion: each one-shot factorization's per-coordinate residual is within 15 %
    /// of the ML floor `σ sqrt(1 − d/N)` and its 3D error below 0.25 % of the scene (one seed
    /// of 50 may miss either), and the rank-4 gap σ4/σ5 exceeds 100 on every seed (ECCV'96). Motion toward the scene is worse: its median 3D error is more
    /// than 3 times the lateral one.
    #[test]
    fn noisy_lateral_and_circular_motion_reach_noise_level_and_toward_is_flagged_worse() {
        let (views, points, sigma) = (10, 50, 1.0);
        let floor = ml_residual_floor(
            sigma,
            projective_dof(views, points),
            projective_measurements(views * points),
        );
        let sweep = |motion: Motion| {
            let (mut cost, mut e3, mut gap) = (vec![], vec![], vec![]);
            for seed in 0..50 {
                let s = scene(motion, views, sigma, seed);
                let f = factorize_tracks(&s.tracks, &FactorizeOptions::default()).unwrap();
                cost.push(f.info.normalized_cost_px / floor);
                e3.push(error_3d(&f, &s));
                gap.push(1.0 / f.info.rank_gap);
            }
            (cost, e3, gap)
        };
        let mut lateral_3d = vec![];
        for motion in [Motion::Lateral, Motion::Circular] {
            let (cost, e3, inverse_gap) = sweep(motion);
            assert_per_trial(&cost, 1.15, 1, &format!("{motion:?}: cost / ML floor"));
            assert_per_trial(&e3, 0.25, 1, &format!("{motion:?}: 3D error (%)"));
            assert_per_trial(
                &inverse_gap,
                1.0 / 100.0,
                0,
                &format!("{motion:?}: 1 / rank gap"),
            );
            lateral_3d.push(median(&e3));
        }
        let toward_3d = median(&sweep(Motion::Toward).1);
        assert!(
            toward_3d > 3.0 * lateral_3d[0],
            "median 3D error (%): toward {toward_3d}, lateral {}",
            lateral_3d[0]
        );
    }

    #[test]
    fn iterations_from_affine_depths_converge_and_improve_on_one_shot() {
        let s = scene(Motion::Circular, 10, 0.0, 7);
        let opts = FactorizeOptions {
            start: DepthStart::Affine,
            iterations: 300,
            tolerance: 0.0,
            ..FactorizeOptions::default()
        };
        let f = factorize_tracks(&s.tracks, &opts).unwrap();
        assert!(f.info.mean_error_px < 1e-3, "{:?}", f.info.history_px);
        let h = &f.info.history_px;
        assert!(h[h.len() - 1] < 1e-2 * h[0], "{h:?}");
        let s = scene(Motion::Lateral, 10, 1.0, 2);
        let one = factorize_tracks(&s.tracks, &FactorizeOptions::default()).unwrap();
        let it = factorize_tracks(
            &s.tracks,
            &FactorizeOptions {
                iterations: 20,
                ..FactorizeOptions::default()
            },
        )
        .unwrap();
        assert!(it.info.mean_error_px <= one.info.mean_error_px);
        assert!(it.info.factorizations > 1);
    }

    #[test]
    fn standardization_matters_and_bad_input_is_refused() {
        let s = scene(Motion::Lateral, 10, 0.5, 1);
        let good = factorize_tracks(&s.tracks, &FactorizeOptions::default()).unwrap();
        let raw = factorize_tracks(
            &s.tracks,
            &FactorizeOptions {
                standardization: Standardization::None,
                ..FactorizeOptions::default()
            },
        );
        let raw = raw.unwrap();
        assert!(
            raw.info.mean_error_px > 3.0 * good.info.mean_error_px,
            "{} vs {}",
            raw.info.mean_error_px,
            good.info.mean_error_px
        );
        let unit = factorize_tracks(
            &s.tracks,
            &FactorizeOptions {
                standardization: Standardization::TriggsUnitBox,
                ..FactorizeOptions::default()
            },
        )
        .unwrap();
        assert!(unit.info.mean_error_px < 2.0 * good.info.mean_error_px);
        let x = observations(&s);
        assert!(factorize(&x[..1], &FactorizeOptions::default()).is_err());
        let short: Vec<Vec<Vec2>> = x.iter().map(|v| v[..7].to_vec()).collect();
        assert!(factorize(&short, &FactorizeOptions::default()).is_err());
        let mut ragged = x.clone();
        ragged[3].pop();
        assert!(factorize(&ragged, &FactorizeOptions::default()).is_err());
        let mut bad = x.clone();
        bad[2][5].x = f64::NAN;
        assert!(factorize(&bad, &FactorizeOptions::default()).is_err());
        // Unstandardized, points this far out are at infinity (`|w| ≤ 10⁻¹⁴ ‖x‖`): the first
        // in point-major order is named, before any pair is fitted.
        let mut far = x.clone();
        far[4][7].x = 1e15;
        far[2][7].y = -1e15;
        far[1][9].x = 1e15;
        let raw = FactorizeOptions {
            standardization: Standardization::None,
            ..FactorizeOptions::default()
        };
        let e = factorize(&far, &raw).unwrap_err();
        assert!(matches!(e, MvgError::InvalidInput { .. }), "{e}");
        assert!(
            e.to_string().contains("point 7 of view 2 is at infinity"),
            "{e}"
        );
        let mut t = s.tracks.clone();
        t.clear(4, 9);
        let e = factorize_tracks(&t, &FactorizeOptions::default()).unwrap_err();
        assert!(e.to_string().contains("track 9"), "{e}");
    }

    #[test]
    fn result_is_thread_count_independent() {
        let s = scene(Motion::Circular, 12, 1.0, 5);
        let bits = |d: &Mat<f64>| {
            let n = d.ncols();
            (0..n)
                .flat_map(|p| d.col_as_slice(p).iter().map(|v| v.to_bits()))
                .collect::<Vec<_>>()
        };
        same_for_thread_counts(&THREAD_COUNTS, || {
            let r = factorize_tracks(&s.tracks, &FactorizeOptions::default()).unwrap();
            (r.cameras, r.points, bits(&r.depths))
        });
    }
}
