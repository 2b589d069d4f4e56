//! Iterative projective factorization: re-read the depths from the factorization and
//! refactorize (Triggs, CVPR'96 §4.1 "Iterative Factorization"; the
//! one-shot method it extends is Sturm & Triggs, ECCV'96, §3.3).
//!
//! One iteration, from depths `λ_ip` and standardized homogeneous image points `x_ip`:
//!
//! ```text
//!   W = [λ_ip x_ip]  (3m × n);   balance W (or Λ);   W ≈ P X  (rank 4);
//!   λ'_ip = x_ipᵀ (P_i X_p) / ‖x_ip‖²                      (the component of the
//!                                                          reprojection along x_ip);
//!   costs: ‖W − P X‖_F / ‖W‖_F (balanced W) and ‖dehom(x_ip) − dehom(P_i X_p)‖.
//! ```
//!
//! The reprojected `λ'` are the least-squares depths `min_λ ‖λ x_ip − P_i X_p‖`, so with
//! exact depths the iteration is a fixed point, and it may be started from any depths — the
//! affine ones `λ_ip = 1` included (no fundamental matrix at all), though it is slow when
//! started far from the solution. Iteration count 1 is the one-shot factorization.
//!
//! What is minimized is the algebraic residual of the balanced `W`, not the image error, so
//! the image error is measured separately (see [`ReprojectionError`]) and the iterate with
//! the smallest one is returned, not the last.
//!
//! # False solutions
//!
//! Minimizing `‖W − P X‖` over the depths admits trivial and degenerate minima (Oliensis &
//! Hartley, "Iterative extensions of the Sturm/Triggs algorithm: convergence and
//! nonconvergence", PAMI 2007): the residual falls to zero if all depths vanish, if only one
//! view keeps non-zero depths (rank ≤ 3) or only four points do (rank ≤ 4), without the
//! factorization explaining the images. `λ'` is a projection of `W` onto its rank-4 part, so
//! `‖Λ' ∘ x‖ ≤ ‖W‖`: without balancing the views and points that the rank-4 model fits worst
//! lose weight at every step, which is the drift towards those minima. Balancing resets the
//! row and column weights, but a view or point that the rank-4 part no longer contains still
//! reprojects to near-zero depths. Three concrete signs are watched ([`DegeneracyGuard`]),
//! all on the reprojected depths `λ'` of each iterate, in the scale of the `W` that was
//! factorized:
//!
//! 1. *Collapse*: a view's share `‖λ'_i·‖ / mean_j ‖λ'_j·‖` or a point's share
//!    `‖λ'_·p‖ / mean_q ‖λ'_·q‖` below [`DegeneracyGuard::min_share`] (the view or point has
//!    left the factorization). Example: unbalanced iteration from affine depths with all but
//!    four points scaled by `10⁻²` on the circular scene — those four columns span the rank-4
//!    part, the other points' shares decay geometrically (`0.10 → 4.8·10⁻³` in 50
//!    iterations, `10⁻¹¹` in 400) while the algebraic residual falls and the image error
//!    stays at 53 px.
//! 2. *Sign changes*: more than [`DegeneracyGuard::max_sign_change_fraction`] of the depths
//!    with `sign λ'_ip ≠ sign λ_ip` (zero counts as a change) in one iteration after the
//!    first — depths passing through zero, which a consistent reconstruction does not do.
//!    (The first factorization may correct the signs of a poor start; that is only reported.)
//! 3. *Divergence*: the image error rising (by more than the tolerance) while the algebraic
//!    residual falls, for [`DegeneracyGuard::max_divergent_iterations`] iterations in a row,
//!    to more than [`DegeneracyGuard::divergence_margin`] above the best. Example: affine
//!    depths on the forward-motion scene (protocol B `toward`, noise-free): 5.09 → 5.51 px in
//!    four iterations. A smaller rise is the normal end with noisy data
//!    ([`StopReason::PastMinimum`]): the fixed point of the algebraic cost is not the image
//!    optimum.
//!
//! An iterate showing 1 or 2 (or a reprojection at infinity) is not acceptable: the iteration
//! stops and the best acceptable earlier iterate is returned with a warning, or, when there
//! is none, a [`MvgError::Degenerate`] error. Initial depths that are collapsed already (a
//! share below the threshold in the balanced start) are refused with their own diagnosis.
//! On 3 the iteration stops with a warning; the rising iterates are never the best.
//!
//! Units of the image error: the standardized frame of `x`, or pixels when the image
//! transforms `x = T_i x_px` are passed (`d = ‖dehom(T_i⁻¹ x_ip) − dehom(T_i⁻¹ P_i X_p)‖`);
//! the cameras are always returned in the standardized frame
//! ([`Iterated::cameras_in_pixels`] gives `T_i⁻¹ P_i`).
//!
//! Determinism: everything outside [`rank4_factorize`] is sequential, and that is
//! independent of the thread count, so the result is too.

use super::balance::{balance_depths, balance_scales, BalanceOptions, Balancing};
use super::lines::cameras_from_stack;
use super::observations::{
    check_at_infinity, depth_shares, track_shape, Observations, Reprojected,
};
use super::rank4::{rank4_factorize, Rank4, Rank4Method};
use crate::error::{MvgError, Result};
use crate::geom::{Mat34, Vec3, Vec4};
use crate::standardize::ImageTransform;
use faer::Mat;

/// Thresholds of the false-solution guard (module documentation, "False solutions").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DegeneracyGuard {
    /// An iterate whose smallest view or point share of the reprojected depths (norm of the
    /// row or column over the mean of those norms) is below this is degenerate. Default
    /// `1e-3`: with balancing the shares of healthy iterates stay within a few times the
    /// spread of `‖x_ip‖` (above 0.3 on the protocol B scenes).
    pub min_share: f64,
    /// An iterate in which more than this fraction of the depths changes sign is degenerate.
    /// Default `0.05`.
    pub max_sign_change_fraction: f64,
    /// Stop after this many consecutive iterations with the image error rising while the
    /// algebraic residual falls. Default 3; 0 disables the test (the iteration then runs to
    /// its tolerance or `max_iterations`).
    pub max_divergent_iterations: usize,
    /// When the iteration stops on such a rise, it is a divergence (a warning) if the image
    /// RMS has risen more than this fraction above the smallest one seen, and the normal end
    /// of the iteration ([`StopReason::PastMinimum`]) otherwise. Default `0.05`: with noise
    /// the fixed point of the algebraic cost reprojects 0.5–2 % worse than the best iterate
    /// on the protocol B scenes, while the drift of an affine start on forward motion rises
    /// by 8 % within four iterations.
    pub divergence_margin: f64,
}

impl Default for DegeneracyGuard {
    fn default() -> Self {
        DegeneracyGuard {
            min_share: 1e-3,
            max_sign_change_fraction: 0.05,
            max_divergent_iterations: 3,
            divergence_margin: 0.05,
        }
    }
}

/// Options of [`iterate_factorization`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IterateOptions {
    /// Balancing before each factorization (default [`Balancing::Measurement`]).
    pub balancing: Balancing,
    /// Stopping rule of that balancing.
    pub balance: BalanceOptions,
    /// How each rank-4 factorization is computed (default [`Rank4Method::Auto`]).
    pub rank4: Rank4Method,
    /// At most this many factorizations (default 500; 1 is the one-shot method).
    pub max_iterations: usize,
    /// Converged when the relative change `δ_k = |c_k − c_{k−1}| / c_{k−1}` of the image RMS
    /// and the change still ahead under linear convergence, `δ_k r / (1 − r)` with
    /// `r = δ_k / δ_{k−1} < 1`, are both at most `tolerance` (default `1e-6`). The
    /// extrapolation keeps a slow crawl (`r` near 1, as from affine depths on forward motion)
    /// from passing for convergence.
    pub tolerance: f64,
    /// Converged when the image RMS is at most this (absolute, in the units of the cost;
    /// default `1e-12`): noise-free data converge linearly towards zero error, where the
    /// relative change never becomes small.
    pub cost_floor: f64,
    /// The false-solution guard.
    pub guard: DegeneracyGuard,
}

impl Default for IterateOptions {
    fn default() -> Self {
        IterateOptions {
            balancing: Balancing::Measurement,
            balance: BalanceOptions::default(),
            rank4: Rank4Method::Auto,
            max_iterations: 500,
            tolerance: 1e-6,
            cost_floor: 1e-12,
            guard: DegeneracyGuard::default(),
        }
    }
}

impl IterateOptions {
    /// These options with at most one factorization: the one-shot method.
    pub fn one_shot(self) -> Self {
        IterateOptions {
            max_iterations: 1,
            ..self
        }
    }
}

/// The frame the image errors are measured in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum CostFrame {
    /// The standardized coordinates of `x` as given.
    Standardized,
    /// Pixels, through the image transforms passed.
    Pixels,
}

/// Image error of a reconstruction: the distances `d_ip = ‖dehom(x_ip) − dehom(P_i X_p)‖`
/// over all `V = m n` observations, the sign of `P_i X_p` ignored.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ReprojectionError {
    /// `Σ d_ip / V`.
    pub mean: f64,
    /// `(Σ d_ip² / V)^{1/2}`: the per-point Euclidean RMS (docs/conventions.md, `rms_point`; the
    /// per-coordinate `normalized_cost` is this over `√2`).
    pub rms: f64,
    /// `max d_ip`.
    pub max: f64,
    /// Observations whose reprojection `P_i X_p` is at infinity (then every figure is `+∞`).
    pub at_infinity: usize,
}

/// The costs and guard measures of one iteration.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct IterationCost {
    /// 1-based iteration (factorization) number.
    pub iteration: usize,
    /// `‖W − P X‖_F / ‖W‖_F` of the balanced `W`.
    pub algebraic: f64,
    /// Image error of this iterate's `P`, `X`.
    pub reprojection: ReprojectionError,
    /// `σ1/σ4` of the balanced `W` ([`Rank4::conditioning`]).
    pub conditioning: f64,
    /// `σ4/σ5` of the balanced `W` ([`Rank4::rank_gap`]).
    pub rank_gap: f64,
    /// Depths whose sign the reprojection changed (`sign λ'_ip ≠ sign λ_ip`).
    pub sign_changes: usize,
    /// Smallest view share of the reprojected depths, `min_i ‖λ'_i·‖ / mean_j ‖λ'_j·‖`.
    pub min_view_share: f64,
    /// Smallest point share, `min_p ‖λ'_·p‖ / mean_q ‖λ'_·q‖`.
    pub min_point_share: f64,
}

/// Why the iteration stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum StopReason {
    /// The image error met the tolerance or the floor.
    Converged,
    /// [`IterateOptions::max_iterations`] factorizations were run.
    MaxIterations,
    /// An iterate was degenerate (collapse or sign changes), or a balancing or factorization
    /// failed on the reprojected depths.
    Degenerate,
    /// The image error rose, while the algebraic residual fell, for
    /// [`DegeneracyGuard::max_divergent_iterations`] iterations and by less than
    /// [`DegeneracyGuard::divergence_margin`]: it has passed its minimum along the iteration
    /// and the later iterates approach the fixed point of the algebraic cost, which reprojects
    /// slightly worse. A normal end with noisy data (counts as converged).
    PastMinimum,
    /// The image error rose, while the algebraic residual fell, by more than the margin: the
    /// iteration is moving away from the images (a warning).
    Diverging,
}

/// The result of [`iterate_factorization`]: the best iterate and the record of the run.
#[derive(Debug, Clone)]
pub struct Iterated {
    /// Cameras `P_i` of the best iterate, in the standardized frame of `x`.
    pub p: Vec<Mat34>,
    /// Points `X_p` of the best iterate.
    pub x: Vec<Vec4>,
    /// The reprojected depths `λ'_ip = x_ipᵀ P_i X_p / ‖x_ip‖²` of the best iterate (`m × n`,
    /// consistent with `p` and `x`; the start for continuing the iteration).
    pub depths: Mat<f64>,
    /// Factorizations run.
    pub iterations: usize,
    /// The iteration the result comes from (1-based).
    pub best_iteration: usize,
    /// Image error of the best iterate.
    pub reprojection: ReprojectionError,
    /// Frame of every image error reported.
    pub frame: CostFrame,
    /// `σ1/σ4` of the balanced `W` of the best iterate.
    pub conditioning: f64,
    /// `σ4/σ5` of the balanced `W` of the best iterate.
    pub rank_gap: f64,
    /// Costs of every iteration run, in order.
    pub history: Vec<IterationCost>,
    /// Why the iteration stopped.
    pub stop: StopReason,
    /// `stop` is [`StopReason::Converged`] or [`StopReason::PastMinimum`].
    pub converged: bool,
    /// What the guard or the balancing reported.
    pub warnings: Vec<String>,
}

impl Iterated {
    /// The cameras in pixels, `T_i⁻¹ P_i`, for the transforms with `x = T_i x_px`.
    pub fn cameras_in_pixels(&self, transforms: &[ImageTransform]) -> Result<Vec<Mat34>> {
        if transforms.len() != self.p.len() {
            return Err(MvgError::argument(
                "transforms",
                format!(
                    "expected one per view ({}), got {}",
                    self.p.len(),
                    transforms.len()
                ),
            ));
        }
        Ok(self
            .p
            .iter()
            .zip(transforms)
            .map(|(p, t)| t.unstandardize_camera(p))
            .collect())
    }
}

/// The affine depths `λ_ip = 1` (`views × points`), the start that needs no fundamental
/// matrix.
pub fn affine_depths(views: usize, points: usize) -> Mat<f64> {
    Mat::ones(views, points)
}

/// Iterative projective factorization from initial depths (module documentation).
///
/// `x[i][p]`: the standardized homogeneous image point of point `p` in view `i`; `depths`:
/// the initial `λ_ip` (`m × n`), e.g. [`super::chain_depths`] or [`affine_depths`];
/// `transforms`: when given (one per view, `x = T_i x_px`), every image error is in pixels,
/// otherwise in the standardized frame.
///
/// Preconditions (checked at the boundary, e.g. by [`super::factorize`]): complete tracks in
/// `m ≥ 2` views of `n ≥ 6` points, finite and none at infinity in its error frame; `m × n`
/// finite depths, not all zero; one transform per view; `max_iterations ≥ 1`, finite
/// non-negative `tolerance`, `cost_floor`, `min_share` and `divergence_margin`, and
/// `max_sign_change_fraction` in `[0, 1]`.
///
/// Returns the iterate of smallest image RMS among the acceptable ones. Errors:
/// [`MvgError::Degenerate`] when the first factorization fails, the initial depths are
/// collapsed, or no iterate passes the guard.
pub fn iterate_factorization(
    x: &[Vec<Vec3>],
    depths: &Mat<f64>,
    transforms: Option<&[ImageTransform]>,
    opts: &IterateOptions,
) -> Result<Iterated> {
    let (m, n) = depths.shape();
    let obs = Observations::new(x, transforms);
    let frame = match transforms {
        Some(_) => CostFrame::Pixels,
        None => CostFrame::Standardized,
    };
    let g = &opts.guard;
    // The depths of the next factorization: the caller's, then each iterate's reprojection.
    let mut lambda: Option<Mat<f64>> = None;
    let mut history: Vec<IterationCost> = Vec::new();
    let mut warnings: Vec<String> = Vec::new();
    let mut best: Option<Iterate> = None;
    let mut rising = 0usize;
    let mut last_change: Option<f64> = None;
    let mut balance_warned = false;
    let mut stop = StopReason::MaxIterations;
    for k in 1..=opts.max_iterations {
        let start = lambda.as_ref().unwrap_or(depths);
        let step = factorize_once(&obs, start, opts, &mut balance_warned, &mut warnings);
        let (w_depths, rank4) = match step {
            Ok(s) => s,
            Err(e) if k == 1 => return Err(e),
            Err(e) => {
                warnings.push(format!(
                    "stopped at iteration {k}: the reprojected depths could not be factorized ({e})"
                ));
                stop = StopReason::Degenerate;
                break;
            }
        };
        if k == 1 {
            // A start that is already collapsed is not a drift of the iteration: refuse it
            // with its own diagnosis.
            let ((vs, va), (ps, pa)) = depth_shares(&w_depths);
            for (share, at, what) in [(vs, va, "view"), (ps, pa, "point")] {
                if share < g.min_share {
                    return Err(MvgError::degenerate(
                        format!(
                            "the initial depths of {what} {at} hold {share:.1e} of the mean depth (threshold {:.0e}), so it takes no part in the factorization",
                            g.min_share
                        ),
                        "balance the measurement matrix or the depths (Balancing::Measurement or Balancing::Depths), or rescale the initial depths",
                    ));
                }
            }
        }
        let (cams, pts) = split_factors(&rank4, n);
        let Reprojected {
            depths: mut reprojected,
            sign_changes,
            error: reprojection,
        } = obs.reproject(&cams, &pts, Some(&w_depths));
        let ((view_share, worst_view), (point_share, worst_point)) = depth_shares(&reprojected);
        let cost = IterationCost {
            iteration: k,
            algebraic: rank4.relative_residual(),
            reprojection,
            conditioning: rank4.conditioning(),
            rank_gap: rank4.rank_gap(),
            sign_changes,
            min_view_share: view_share,
            min_point_share: point_share,
        };
        let previous = history.last().copied();
        history.push(cost);

        let changed = sign_changes as f64 / (m * n) as f64;
        if k == 1 && changed > g.max_sign_change_fraction {
            // The first factorization corrects the signs of the start (e.g. chained depths
            // of points near an epipole); only later changes are a drift.
            warnings.push(format!(
                "the first factorization changed the sign of {sign_changes} of the {} initial depths",
                m * n
            ));
        }
        let flags = guard_flags(&cost, (worst_view, worst_point), m * n, g);
        if !flags.is_empty() {
            warnings.push(format!(
                "stopped at iteration {k}: {} — the depths are drifting to a false solution that makes W low-rank without explaining the images",
                flags.join("; ")
            ));
            stop = StopReason::Degenerate;
            break;
        }

        let rms = reprojection.rms;
        if best.as_ref().is_none_or(|b| rms < b.cost.reprojection.rms) {
            best = Some(Iterate {
                cost,
                p: cams,
                x: pts,
                // The last iterate's depths are not needed for another step.
                depths: if k == opts.max_iterations {
                    std::mem::replace(&mut reprojected, Mat::new())
                } else {
                    reprojected.clone()
                },
            });
        }
        if rms <= opts.cost_floor {
            stop = StopReason::Converged;
            break;
        }
        if let Some(prev) = previous {
            let before = prev.reprojection.rms;
            let change = (rms - before).abs() / before;
            // Linear convergence c_k → c* with ratio r leaves about δ_k r / (1 − r) to go;
            // a small step alone does not mean the iteration has stopped moving.
            let ahead = match last_change {
                Some(d) if d > 0.0 && change < d => change * (change / d) / (1.0 - change / d),
                _ => 0.0,
            };
            last_change = Some(change);
            if change.max(ahead) <= opts.tolerance {
                stop = StopReason::Converged;
                break;
            }
            if rms > before * (1.0 + opts.tolerance) && cost.algebraic < prev.algebraic {
                rising += 1;
            } else {
                rising = 0;
            }
            if g.max_divergent_iterations > 0 && rising >= g.max_divergent_iterations {
                let low = best.as_ref().map_or(rms, |b| b.cost.reprojection.rms);
                if rms > low * (1.0 + g.divergence_margin) {
                    warnings.push(format!(
                        "stopped at iteration {k}: the image error rose for {rising} iterations while the algebraic residual fell, to {:.1}% above its minimum ({low:.3e} → {rms:.3e})",
                        100.0 * (rms / low - 1.0)
                    ));
                    stop = StopReason::Diverging;
                } else {
                    stop = StopReason::PastMinimum;
                }
                break;
            }
        }
        lambda = Some(reprojected);
    }
    let iterations = history.len();
    let best = best.ok_or_else(|| {
        MvgError::degenerate(
            format!(
                "no acceptable iterate of the projective factorization: {}",
                warnings.last().map_or("", String::as_str)
            ),
            "start from depths chained through fundamental matrices, balance W, or remove outlying tracks",
        )
    })?;
    let converged = matches!(stop, StopReason::Converged | StopReason::PastMinimum);
    if !converged && best.cost.iteration != iterations {
        warnings.push(format!(
            "returning iteration {} of {iterations} (smallest image RMS {:.3e})",
            best.cost.iteration, best.cost.reprojection.rms
        ));
    }
    Ok(Iterated {
        p: best.p,
        x: best.x,
        depths: best.depths,
        iterations,
        best_iteration: best.cost.iteration,
        reprojection: best.cost.reprojection,
        frame,
        conditioning: best.cost.conditioning,
        rank_gap: best.cost.rank_gap,
        history,
        stop,
        converged,
        warnings,
    })
}

/// The reasons an iterate is not acceptable (module documentation, signs 1 and 2, and
/// reprojections at infinity); `worst` holds the view and the point of smallest share. Sign
/// changes count from the second iteration on.
fn guard_flags(
    cost: &IterationCost,
    worst: (usize, usize),
    depths: usize,
    g: &DegeneracyGuard,
) -> Vec<String> {
    let mut flags = depth_flags(
        (cost.min_view_share, worst.0),
        (cost.min_point_share, worst.1),
        (cost.iteration > 1).then_some(cost.sign_changes),
        depths,
        g,
    );
    if cost.reprojection.at_infinity > 0 {
        flags.push(format!(
            "{} reprojections are at infinity",
            cost.reprojection.at_infinity
        ));
    }
    flags
}

/// The depth tests of the guard: the smallest view and point shares of the depths, with
/// where they are, against `g.min_share`, and (when given) the count of sign changes among the
/// `depths` entries against `g.max_sign_change_fraction`. Empty for a healthy iterate.
pub(crate) fn depth_flags(
    (view_share, view): (f64, usize),
    (point_share, point): (f64, usize),
    sign_changes: Option<usize>,
    depths: usize,
    g: &DegeneracyGuard,
) -> Vec<String> {
    let mut flags = Vec::new();
    for (share, at, what) in [(view_share, view, "view"), (point_share, point, "point")] {
        if share < g.min_share {
            flags.push(format!(
                "{what} {at} holds {share:.1e} of the mean depth (threshold {:.0e})",
                g.min_share
            ));
        }
    }
    if let Some(changed) = sign_changes {
        if changed as f64 / depths.max(1) as f64 > g.max_sign_change_fraction {
            flags.push(format!(
                "{changed} of {depths} depths changed sign (threshold {:.0}%)",
                100.0 * g.max_sign_change_fraction
            ));
        }
    }
    flags
}

/// One kept iterate.
struct Iterate {
    cost: IterationCost,
    p: Vec<Mat34>,
    x: Vec<Vec4>,
    depths: Mat<f64>,
}

/// Image error of cameras and homogeneous points against standardized homogeneous image
/// points `x[i][p]` ([`ReprojectionError`]); in pixels when `transforms` (`x = T_i x_px`) are
/// given, in the frame of `x` otherwise.
///
/// Errors: no views, shapes that do not agree, or an image point at infinity (invalid input).
pub fn reprojection_error(
    x: &[Vec<Vec3>],
    cameras: &[Mat34],
    points: &[Vec4],
    transforms: Option<&[ImageTransform]>,
) -> Result<ReprojectionError> {
    let (_, n) = track_shape(x, 1, 0, "the reprojection error")?;
    if cameras.len() != x.len() || points.len() != n {
        return Err(MvgError::argument(
            "x",
            format!(
                "{} cameras and {} points do not match the image points ({} views of {n} points)",
                cameras.len(),
                points.len(),
                x.len()
            ),
        ));
    }
    if transforms.is_some_and(|t| t.len() != x.len()) {
        return Err(MvgError::argument("transforms", "expected one per view"));
    }
    check_at_infinity(x, transforms)?;
    Ok(Observations::new(x, transforms)
        .reproject(cameras, points, None)
        .error)
}

/// `W = [λ_ip x_ip]` (`3m × n`).
pub fn measurement_matrix(x: &[Vec<Vec3>], depths: &Mat<f64>) -> Mat<f64> {
    Observations::new(x, None)
        .balanced_measurement(depths, None)
        .1
}

/// Balance and factorize once; returns the depths of the balanced `W` (`λ_ip` times the
/// positive balancing factors) and its factorization.
fn factorize_once(
    obs: &Observations,
    lambda: &Mat<f64>,
    opts: &IterateOptions,
    balance_warned: &mut bool,
    warnings: &mut Vec<String>,
) -> Result<(Mat<f64>, Rank4)> {
    let ((depths, w), report) = match opts.balancing {
        Balancing::None => (obs.balanced_measurement(lambda, None), None),
        Balancing::Depths => {
            let mut l = lambda.clone();
            let report = balance_depths(l.as_mut(), &opts.balance)?;
            (obs.balanced_measurement(&l, None), Some(report))
        }
        Balancing::Measurement => {
            // The scheme of `balance_measurement` on W = [λ_ip x_ip], run on its triplet norms
            // λ_ip² ‖x_ip‖² alone: the balanced W is [(r_i c_p λ_ip) x_ip], so its depths are
            // the rescaled λ and W is formed once, already balanced.
            let (m, n) = lambda.shape();
            let s = balance_scales(
                obs.triplet_norms(lambda).as_ref(),
                n as f64 / m as f64,
                1.0,
                &opts.balance,
                "measurement matrix",
            )?;
            let measured = obs.balanced_measurement(lambda, Some((&s.rows, &s.cols)));
            (measured, Some(s.report))
        }
    };
    if let Some(r) = report {
        if !r.converged && !*balance_warned {
            *balance_warned = true;
            warnings.push(format!(
                "the balancing did not reach its tolerance in {} sweeps (last change {:.1e})",
                r.sweeps, r.last_change
            ));
        }
    }
    Ok((depths, rank4_factorize(w.as_ref(), opts.rank4)?))
}

/// The cameras and points of a rank-4 factorization of a `3m × k` matrix, from its first
/// `n ≤ k` columns.
pub(crate) fn split_factors(r: &Rank4, n: usize) -> (Vec<Mat34>, Vec<Vec4>) {
    let pts = (0..n).map(|p| Vec4::from_fn(|a, _| r.x[(a, p)])).collect();
    (cameras_from_stack(r.p.as_ref()), pts)
}

#[cfg(test)]
pub(crate) mod tests_support {
    use super::*;
    use crate::geom::Vec2;
    use crate::standardize::Standardization;
    use crate::standardize::{standardize_views, StandardizedViews};
    use crate::synth::{sturm_triggs, Motion, Noise, Scene, SynthOptions};
    use crate::tracks::Tracks;

    pub(crate) fn scene(motion: Motion, sigma: f64, seed: u64) -> Scene {
        let noise = if sigma > 0.0 {
            Noise::Gaussian { sigma }
        } else {
            Noise::None
        };
        sturm_triggs(motion, &SynthOptions::seeded(seed).with_noise(noise)).unwrap()
    }

    pub(crate) fn pixels(t: &Tracks) -> Vec<Vec<Vec2>> {
        (0..t.views())
            .map(|i| (0..t.tracks()).map(|p| t.get(i, p).unwrap()).collect())
            .collect()
    }

    pub(crate) fn standardized(s: &Scene) -> StandardizedViews {
        standardize_views(&pixels(&s.tracks), Standardization::Hartley).unwrap()
    }

    pub(crate) fn true_depths(s: &Scene, v: &StandardizedViews) -> Mat<f64> {
        let cams: Vec<Mat34> = s
            .projective_cameras()
            .iter()
            .zip(&v.transforms)
            .map(|(p, t)| t.standardize_camera(p))
            .collect();
        Observations::new(&v.x, None)
            .reproject(&cams, &s.homogeneous_points(), None)
            .depths
    }

    /// Depths chained serially through 8-point fundamental matrices (pixels → standardized).
    pub(crate) fn chain_start(s: &Scene, v: &StandardizedViews) -> Mat<f64> {
        crate::testing::serial_chain_depths(&s.tracks, v)
    }
}

#[cfg(test)]
mod tests {
    use super::tests_support::*;
    use super::*;
    use crate::factorize::affine::affine_factorize;
    use crate::geom::hom;
    use crate::metrics::{ml_residual_floor, projective_dof, projective_measurements};
    use crate::standardize::Standardization;
    use crate::synth::Motion;
    use crate::testing::{
        assert_count_failing, assert_per_trial, same_for_thread_counts, THREAD_COUNTS,
    };

    const BALANCINGS: [Balancing; 3] = [Balancing::Measurement, Balancing::Depths, Balancing::None];

    fn run(s: &crate::synth::Scene, depths: &Mat<f64>, opts: &IterateOptions) -> Result<Iterated> {
        let v = standardized(s);
        iterate_factorization(&v.x, depths, Some(&v.transforms), opts)
    }

    /// Seeds of the sweeps (geometry and noise both drawn from the seed).
    const SWEEP: std::ops::Range<u64> = 0..50;

    #[test]
    fn true_depths_are_a_fixed_point() {
        // Per trial, noise-free: the first factorization from the true depths already
        // reprojects exactly (in pixels, through the returned pixel cameras too), the run
        // converges without warnings, and continuing from the returned depths stays exact.
        for motion in [Motion::Lateral, Motion::Circular] {
            for balancing in BALANCINGS {
                let opts = IterateOptions {
                    balancing,
                    ..Default::default()
                };
                let exact: Vec<bool> = SWEEP
                    .map(|seed| {
                        let s = scene(motion, 0.0, seed);
                        let v = standardized(&s);
                        let d = true_depths(&s, &v);
                        let r =
                            iterate_factorization(&v.x, &d, Some(&v.transforms), &opts).unwrap();
                        let cams = r.cameras_in_pixels(&v.transforms).unwrap();
                        let px: Vec<Vec<Vec3>> = pixels(&s.tracks)
                            .iter()
                            .map(|row| row.iter().map(hom).collect())
                            .collect();
                        let e = reprojection_error(&px, &cams, &r.x, None).unwrap();
                        let again =
                            iterate_factorization(&v.x, &r.depths, Some(&v.transforms), &opts)
                                .unwrap();
                        r.frame == CostFrame::Pixels
                            && r.converged
                            && r.warnings.is_empty()
                            && r.history[0].reprojection.rms < 1e-9
                            && e.max < 1e-9
                            && again.history[0].reprojection.rms < 1e-9
                    })
                    .collect();
                assert_count_failing(&exact, 0, &format!("{motion:?} {balancing:?}: fixed point"));
            }
        }
    }

    #[test]
    fn affine_start_converges_to_zero_error_without_any_fundamental_matrix() {
        // Lateral motion with parallel optical axes: λ_ip = Z_p + 200 in every view, so the
        // affine depths are exact up to column scalings and the first factorization is exact.
        let lateral: Vec<bool> = SWEEP
            .map(|seed| {
                let s = scene(Motion::Lateral, 0.0, seed);
                let r = run(&s, &affine_depths(10, 50), &IterateOptions::default()).unwrap();
                r.converged && r.history[0].reprojection.rms < 1e-9
            })
            .collect();
        assert_count_failing(&lateral, 0, "lateral: affine depths exact at once");
        // Circular motion: the affine start is tens of pixels off; per trial the iteration
        // converges to zero error, the image error never rising on the way (by more than
        // rounding at zero error, 10⁻⁹ px).
        for balancing in BALANCINGS {
            let opts = IterateOptions {
                balancing,
                ..Default::default()
            };
            let (mut converged, mut far, mut monotone) = (vec![], vec![], vec![]);
            for seed in SWEEP {
                let s = scene(Motion::Circular, 0.0, seed);
                let r = run(&s, &affine_depths(10, 50), &opts).unwrap();
                let h = &r.history;
                converged.push(r.converged && r.reprojection.rms < 1e-9);
                far.push(h[0].reprojection.rms > 10.0);
                monotone.push(
                    h.windows(2).all(|w| {
                        w[1].reprojection.rms <= w[0].reprojection.rms * (1.0 + 1e-9) + 1e-9
                    }),
                );
            }
            let what = format!("circular {balancing:?} from affine depths");
            assert_count_failing(&far, 0, &format!("{what}: first iterate above 10 px"));
            assert_count_failing(&converged, 0, &format!("{what}: converges to zero error"));
            assert_count_failing(&monotone, 0, &format!("{what}: image error never rises"));
        }
    }

    /// Per-point reprojection RMS of an ML reconstruction of the 10-view, 50-point
    /// Sturm–Triggs scenes at noise `sigma`: √2 times the per-coordinate floor.
    fn per_point_floor(sigma: f64) -> f64 {
        std::f64::consts::SQRT_2
            * ml_residual_floor(
                sigma,
                projective_dof(10, 50),
                projective_measurements(10 * 50),
            )
    }

    #[test]
    fn with_noise_iteration_is_no_worse_than_one_shot_and_reaches_the_ml_floor() {
        // Per trial: the iterated RMS within 15 % of the ML floor (the factorization minimizes
        // an algebraic error, not the image error); at most one trial of the 50 per motion and
        // start above it. Iterating never ends worse than the one-shot factorization in RMS, the
        // image error that picks the returned iterate (the mean error may rise by 0.1 %).
        let opts = IterateOptions::default();
        let floor = per_point_floor(1.0);
        for motion in [Motion::Lateral, Motion::Circular] {
            for name in ["chain", "affine"] {
                let mut ratios = Vec::new();
                let mut no_worse = Vec::new();
                for seed in SWEEP {
                    let s = scene(motion, 1.0, seed);
                    let v = standardized(&s);
                    let d = match name {
                        "chain" => chain_start(&s, &v),
                        _ => affine_depths(10, 50),
                    };
                    let once = run(&s, &d, &opts.one_shot()).unwrap();
                    let it = run(&s, &d, &opts).unwrap();
                    ratios.push(it.reprojection.rms / floor);
                    no_worse.push(it.converged && it.reprojection.rms <= once.reprojection.rms);
                }
                let what = format!("{motion:?} from {name} depths: iterated RMS / ML floor");
                assert_per_trial(&ratios, 1.15, 1, &what);
                assert_count_failing(&no_worse, 0, &format!("{what}: no worse than one shot"));
            }
        }
    }

    #[test]
    fn with_noise_iteration_beats_affine_depths_on_circular_motion() {
        // On circular motion the affine depths are far from projective: one factorization from
        // them stays ten times above what iterating reaches, on every seed.
        let opts = IterateOptions::default();
        let gains: Vec<f64> = SWEEP
            .map(|seed| {
                let s = scene(Motion::Circular, 1.0, seed);
                let d = affine_depths(10, 50);
                let once = run(&s, &d, &opts.one_shot()).unwrap();
                let it = run(&s, &d, &opts).unwrap();
                // Below 0.1 when iterating gains more than tenfold.
                it.reprojection.rms / once.reprojection.rms
            })
            .collect();
        assert_per_trial(
            &gains,
            0.1,
            0,
            "circular: iterated / one-shot RMS from affine depths",
        );
    }

    /// Whether the noise-free forward-motion scene of `seed`, iterated from `λ = 1`, stops as
    /// diverging with every mark of it: the image error rising for the guard's count of
    /// iterations past the first (the best, returned) while the algebraic residual falls; and
    /// whether chained depths of the same scene converge to zero error instead.
    fn affine_forward_diverges(seed: u64) -> (bool, bool) {
        let s = scene(Motion::Toward, 0.0, seed);
        let r = run(&s, &affine_depths(10, 50), &IterateOptions::default()).unwrap();
        let g = DegeneracyGuard::default();
        let h = &r.history;
        let last = h[r.iterations - 1];
        let diverged = r.stop == StopReason::Diverging
            && !r.converged
            && r.best_iteration == 1
            && r.iterations == 1 + g.max_divergent_iterations
            && r.warnings.iter().any(|w| w.contains("rose"))
            && last.reprojection.rms > (1.0 + g.divergence_margin) * h[0].reprojection.rms
            && last.algebraic < h[0].algebraic
            && r.reprojection == h[0].reprojection;
        let v = standardized(&s);
        let opts = IterateOptions::default();
        let c = iterate_factorization(&v.x, &chain_start(&s, &v), Some(&v.transforms), &opts);
        let chained = c.is_ok_and(|c| c.converged && c.reprojection.rms < 1e-9);
        (diverged, chained)
    }

    #[test]
    fn affine_start_on_forward_motion_is_stopped_as_diverging() {
        // Noise-free forward motion: from λ = 1 the image error first rises while the
        // algebraic residual falls (5.09 → 5.51 px in four iterations on seed 1). Measured: 32
        // of the 50 scenes stop as diverging; on the others the rise stays within the
        // divergence margin (stopped past the minimum) or the error turns down again after it.
        // Chained depths converge on every scene.
        let (diverged, chained): (Vec<bool>, Vec<bool>) =
            SWEEP.map(affine_forward_diverges).unzip();
        assert_count_failing(
            &diverged,
            20,
            "affine start on forward motion stopped as diverging",
        );
        assert_count_failing(&chained, 0, "chained start on forward motion converges");
    }

    /// Whether unbalanced iteration of the noise-free circular scene of `seed`, from affine
    /// depths with all but four points scaled by 10⁻², is stopped as a collapse onto those
    /// four columns (the others' depths decaying geometrically, from a start that is not
    /// collapsed) and returns an iterate from before the collapse; and whether the balanced
    /// iteration, for which the same start is only a rescaling (a gauge change), converges.
    fn four_point_collapse_is_stopped(seed: u64) -> (bool, bool) {
        let s = scene(Motion::Circular, 0.0, seed);
        let mut d = affine_depths(10, 50);
        for p in 4..50 {
            d.col_mut(p).iter_mut().for_each(|v| *v *= 1e-2);
        }
        let g = DegeneracyGuard {
            max_divergent_iterations: 0,
            ..Default::default()
        };
        let opts = IterateOptions {
            balancing: Balancing::None,
            guard: g,
            ..Default::default()
        };
        let r = run(&s, &d, &opts).unwrap();
        let (first, last) = (r.history[0], *r.history.last().unwrap());
        let stopped = r.stop == StopReason::Degenerate
            && last.min_point_share < g.min_share
            && first.min_point_share > 10.0 * g.min_share
            && last.algebraic < first.algebraic
            && r.warnings.iter().any(|w| w.contains("false solution"))
            && r.best_iteration < r.iterations
            && r.history[r.best_iteration - 1].min_point_share >= g.min_share;
        let b = run(&s, &d, &IterateOptions::default());
        let balanced = b.is_ok_and(|b| b.converged && b.reprojection.rms < 1e-9);
        (stopped, balanced)
    }

    #[test]
    fn depths_concentrating_on_four_points_are_stopped_as_collapse() {
        let (stopped, balanced): (Vec<bool>, Vec<bool>) =
            SWEEP.map(four_point_collapse_is_stopped).unzip();
        // Measured: 40 of the 50 scenes are stopped; on the others the depths decay too slowly
        // to cross the guard's share within the iteration limit.
        assert_count_failing(&stopped, 12, "unbalanced collapse onto four points stopped");
        assert_count_failing(
            &balanced,
            0,
            "balanced iteration from the same start converges",
        );
    }

    #[test]
    fn depths_concentrated_in_one_view_without_balancing_are_refused() {
        // Every scene: unbalanced, the start is refused naming a view; balanced, the same
        // depths are harmless.
        let (refused, balanced): (Vec<bool>, Vec<bool>) = SWEEP
            .map(|seed| {
                let s = scene(Motion::Circular, 0.0, seed);
                let mut d = affine_depths(10, 50);
                for i in 1..10 {
                    d.row_mut(i).iter_mut().for_each(|v| *v *= 1e-6);
                }
                let opts = IterateOptions {
                    balancing: Balancing::None,
                    ..Default::default()
                };
                let refused = run(&s, &d, &opts)
                    .is_err_and(|e| e.is_degenerate() && e.to_string().contains("view"));
                let b = run(&s, &d, &IterateOptions::default());
                let balanced = b.is_ok_and(|r| r.converged && r.reprojection.rms < 1e-9);
                (refused, balanced)
            })
            .unzip();
        assert_count_failing(
            &refused,
            0,
            "unbalanced start concentrated in one view refused",
        );
        assert_count_failing(
            &balanced,
            0,
            "balanced iteration from the same start converges",
        );
    }

    #[test]
    fn guard_flags_sign_changes_after_the_first_iteration() {
        let g = DegeneracyGuard::default();
        let cost = |iteration, sign_changes| IterationCost {
            iteration,
            algebraic: 1e-3,
            reprojection: ReprojectionError {
                mean: 1.0,
                rms: 1.0,
                max: 2.0,
                at_infinity: 0,
            },
            conditioning: 2.0,
            rank_gap: 100.0,
            sign_changes,
            min_view_share: 0.9,
            min_point_share: 0.5,
        };
        assert!(guard_flags(&cost(2, 25), (0, 0), 500, &g).is_empty());
        let f = guard_flags(&cost(2, 26), (0, 0), 500, &g);
        assert!(f.len() == 1 && f[0].contains("26 of 500"), "{f:?}");
        assert!(guard_flags(&cost(1, 400), (0, 0), 500, &g).is_empty());
        let mut c = cost(3, 0);
        c.min_view_share = 1e-4;
        c.reprojection.at_infinity = 2;
        let f = guard_flags(&c, (7, 0), 500, &g);
        assert!(f.len() == 2 && f[0].contains("view 7"), "{f:?}");
    }

    #[test]
    fn a_zero_point_column_is_degenerate() {
        // A zero point column cannot be balanced: degenerate, not a panic.
        let s = scene(Motion::Lateral, 0.0, 1);
        let v = standardized(&s);
        let mut zero = affine_depths(10, 50);
        zero.col_mut(3).fill(0.0);
        let e = iterate_factorization(&v.x, &zero, None, &IterateOptions::default());
        assert!(e.unwrap_err().is_degenerate());
        // Mismatched shapes in the error function.
        assert!(reprojection_error(&v.x, &[], &[], None).is_err());
    }

    #[test]
    fn standardized_frame_costs_scale_with_the_transforms() {
        let s = scene(Motion::Circular, 1.0, 5);
        let v = standardized(&s);
        let d = affine_depths(10, 50);
        let o = IterateOptions::default().one_shot();
        let px = iterate_factorization(&v.x, &d, Some(&v.transforms), &o).unwrap();
        let st = iterate_factorization(&v.x, &d, None, &o).unwrap();
        assert_eq!(st.frame, CostFrame::Standardized);
        assert_eq!(px.p, st.p);
        // Hartley scales are per image, so the pixel and standardized RMS differ by a mean
        // scale, and each view's errors by exactly its own scale.
        let cams = px.cameras_in_pixels(&v.transforms).unwrap();
        for i in 0..10 {
            let one = |t: Option<&[ImageTransform]>| {
                reprojection_error(&v.x[i..=i], &px.p[i..=i], &px.x, t)
                    .unwrap()
                    .rms
            };
            let ratio = one(Some(&v.transforms[i..=i])) / one(None);
            assert!((ratio * v.transforms[i].scale() - 1.0).abs() < 1e-12);
            let row: Vec<Vec3> = pixels(&s.tracks)[i].iter().map(hom).collect();
            let direct = reprojection_error(&[row], &cams[i..=i], &px.x, None)
                .unwrap()
                .rms;
            assert!((direct - one(Some(&v.transforms[i..=i]))).abs() < 1e-9);
        }
    }

    #[test]
    fn results_do_not_depend_on_thread_count() {
        let s = scene(Motion::Circular, 1.0, 6);
        let v = standardized(&s);
        let d = chain_start(&s, &v);
        for method in [Rank4Method::Svd, Rank4Method::subspace_default()] {
            let opts = IterateOptions {
                rank4: method,
                ..Default::default()
            };
            same_for_thread_counts(&THREAD_COUNTS, || {
                let r = iterate_factorization(&v.x, &d, None, &opts).unwrap();
                let rms = r.reprojection.rms.to_bits();
                (r.p, r.x, r.depths, r.iterations, rms)
            });
        }
    }

    #[test]
    fn affine_factorization_is_biased_on_perspective_data() {
        // Noise-free circular motion: the affine model leaves tens of pixels, the projective
        // iteration none.
        let s = scene(Motion::Circular, 0.0, 4);
        let a = affine_factorize(&pixels(&s.tracks), Standardization::Hartley).unwrap();
        assert!(a.reprojection.mean > 10.0, "{:?}", a.reprojection);
        let r = run(&s, &affine_depths(10, 50), &IterateOptions::default()).unwrap();
        assert!(r.reprojection.mean < 1e-9);
    }
}
