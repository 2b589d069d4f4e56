//! The robust path shared by every model: the search (LO-MSAC with local optimization), then
//! the M-estimator refit of its consensus over all data, with what differs between models in a
//! [`RobustAdapter`].
//!
//! **The refit.** The consensus model is refined by the model's optimal estimator under the
//! total-distribution cost `ρ(z) = −2 ln((e^{−z/2} + β)/(1 + β))` of a Gaussian inlier peak on a
//! uniform outlier background (Triggs, *Géométrie d'images multiples*, 1999, the robust cost of
//! the statistical chapter), over **every** datum the adapter keeps: for `r`-dimensional
//! σ-normalized residuals, an outlier fraction `ε` and outliers spread over an extent of `W` px,
//! `β = (2π)^{r/2} ε σʳ / ((1 − ε) Wʳ)`, at most `e^{−t²/2}` (`t² = χ²_r(q)`) so that an
//! inlier never weighs less than under a hard threshold. The returned inliers are those of the
//! refit (`e²/σ² < t²`), less what the adapter rejects after it (the parallax gate of `F`,
//! which is then refitted without them, for at most [`GATE_ROUNDS`] rounds).
//!
//! **The noise level.** The first search takes the caller's `σ`; the noise level its consensus
//! says, [`consensus_sigma`] (no lower than `10⁻⁸` of the data's extent, where rounding errors
//! take over), then replaces it for a second search and for the refit (unless the adapter opts
//! out, [`RobustAdapter::searches_at_consensus_noise`]). An inlier's `e²/σ²` is `χ²_r`, so
//! the consensus residuals below the threshold `t² σ²` have mean `σ² r P_{r+2}(t²) / P_r(t²)`
//! (`P_k` the `χ²_k` distribution function: the mean of a `χ²_r` truncated at `t²`); solving
//! that for `σ²` by fixed-point iteration, with the truncation following `σ`, gives the
//! estimate. The residuals are those of a model fitted to the same consensus, which absorbs
//! its `d` parameters' worth of the noise: `m` residuals of an `r`-dimensional error then sum
//! to `σ² (r m − d)` on average, not `σ² r m` (the residual error of a maximum-likelihood fit,
//! Hartley & Zisserman, *Multiple View Geometry*, 2nd ed., §5.1.3), so the sum is shared
//! among `m − d/r` residuals ([`RobustAdapter::MODEL_DOF`]). On a few dozen matches the
//! correction is large — 7 of 25 for `F` — and without it the estimate, and with it the
//! threshold of the second search, falls well below the noise. The truncated cost the search minimizes ranks models well only at the right
//! threshold: below the noise it drops good matches and, with few matches, prefers a wrong
//! model that catches a few outliers (the small house pairs of the real-pairs protocol, noise
//! up to 0.77 px against a caller's 0.5 px); above it, it accepts outliers near the epipolar
//! lines (the corridor and Merton pairs, noise 0.2–0.3 px).

use super::chi2::{chi2_cdf, chi2_quantile};
use super::engine::{RobustOptions, RobustOutcome};
use super::two_view::GATE_ROUNDS;
use crate::error::Result;
use crate::estimate::fundamental::OptimalMethod;
use crate::geom::Vec2;
use crate::optimize::{Loss, SolverOptions};

/// The options of a robust estimation: the hypothesize-and-verify search (options `S`) and,
/// unless `refine` is `None`, the M-estimator refit of its consensus (options `R`;
/// [`RefineOptions`] for the two-view models).
#[derive(Debug, Clone, PartialEq)]
pub struct RobustEstimation<S, R = RefineOptions> {
    /// The search (seed, confidence, `max_trials`, threshold quantile, PROSAC scores…).
    pub search: S,
    /// The refit of the consensus (default on); `None` returns the search's model and mask.
    pub refine: Option<R>,
}

impl<S: Default, R: Default> Default for RobustEstimation<S, R> {
    fn default() -> Self {
        Self {
            search: S::default(),
            refine: Some(R::default()),
        }
    }
}

/// The M-estimator refit of a robust two-view consensus: the optimal estimator, started from
/// the search's model, over **all** correspondences under the total-distribution cost (see
/// the module documentation; Triggs, *Optimal estimation of matching constraints*, SMILE'98,
/// §2.3 and §4.4), so that the cost saturates at the inlier threshold `t² = χ²_r(q)`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RefineOptions {
    /// Reduced (Sampson) or direct (gold standard, the default) refit.
    pub method: OptimalMethod,
    /// Iteration limit and tolerances of the refit. Its `loss` must stay squared: the refit's
    /// kernel is the total-distribution one fitted to the consensus.
    pub solver: SolverOptions,
}

impl RefineOptions {
    /// The refit's solver under the kernel `loss`.
    pub fn solver_with(&self, loss: Loss) -> SolverOptions {
        SolverOptions {
            loss,
            ..self.solver
        }
    }
}

/// What an adapter's search returns: its outcome, the model in pixels, and its own report.
pub type Searched<A> = (
    RobustOutcome<<A as RobustAdapter>::Model>,
    <A as RobustAdapter>::SearchReport,
);

/// One refit's data and settings: the data kept (`keep[k]`), the noise level, the kernel and
/// the model's refit options.
#[derive(Debug, Clone, Copy)]
pub struct RefitJob<'a, R> {
    /// The data the refit runs over.
    pub keep: &'a [bool],
    /// Noise level (px per coordinate).
    pub sigma_px: f64,
    /// The robust kernel.
    pub loss: Loss,
    /// The inlier threshold `t² = χ²_r(q)` on `e²/σ²`.
    pub threshold_sq: f64,
    /// The model's refit options.
    pub options: &'a R,
}

/// One refit's answer.
pub struct Refit<A: RobustAdapter + ?Sized> {
    /// The model of the fit.
    pub model: A::Model,
    /// Iterations of its refinement.
    pub iterations: usize,
    /// `e²/σ²` under the fit of the kept data, in their order.
    pub residuals_sq: Vec<f64>,
    /// What the optimal estimator returned.
    pub fit: A::Fit,
}

impl<A: RobustAdapter + ?Sized> Refit<A> {
    /// A refit's answer from its parts.
    pub fn new(model: A::Model, iterations: usize, residuals_sq: Vec<f64>, fit: A::Fit) -> Self {
        Self {
            model,
            iterations,
            residuals_sq,
            fit,
        }
    }
}

/// What the shared robust path needs of one model. A datum `k` is the `k`-th point of each
/// of the adapter's views.
pub trait RobustAdapter {
    /// The model in pixels.
    type Model: Clone;
    /// What the model's optimal estimator returns (model, covariance, residuals, summary…).
    type Fit;
    /// What the search reports beyond its outcome (model selection and the parallax gate for
    /// `F`, the pose for `E`); the rejections after the refits are recorded in it.
    type SearchReport: Clone;
    /// The search's options ([`RobustOptions`], or those of `F` with its gate).
    type Search: AsRef<RobustOptions>;
    /// The refit's options.
    type Refine;
    /// Codimension `r` of the model: an inlier's `e²/σ²` is `χ²_r`.
    const RESIDUAL_DOF: usize;
    /// Parameters `d` of the model that the consensus' noise level discounts
    /// ([`consensus_sigma`]): the model's degrees of freedom (7 for `F`). The default 0 leaves
    /// the estimate uncorrected.
    const MODEL_DOF: usize = 0;

    /// The points of each view (px), of equal lengths.
    fn views(&self) -> Vec<&[Vec2]>;

    /// Number of data.
    fn len(&self) -> usize {
        self.views()[0].len()
    }

    /// True when there are no data.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The extent `W` (px) over which outliers spread: the larger side of the bounding box of
    /// every view's points.
    fn extent_px(&self) -> f64 {
        let mut lo = Vec2::repeat(f64::INFINITY);
        let mut hi = Vec2::repeat(f64::NEG_INFINITY);
        for p in self.views().into_iter().flatten() {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        (hi - lo).max()
    }

    /// Search the consensus again at the noise level of the first one ([`consensus_sigma`]):
    /// true unless the model says otherwise.
    fn searches_at_consensus_noise(&self) -> bool {
        true
    }

    /// The search (LO-MSAC with this model's solvers) at noise `sigma_px`.
    fn search(&self, sigma_px: f64, options: &Self::Search) -> Result<Searched<Self>>;

    /// `e_k²` in px² of datum `k` under `model` (the error the search scores).
    fn residual_px2(&self, model: &Self::Model, k: usize) -> f64;

    /// [`RobustAdapter::residual_px2`] of every datum.
    fn residuals_px2(&self, model: &Self::Model) -> Vec<f64> {
        (0..self.len())
            .map(|k| self.residual_px2(model, k))
            .collect()
    }

    /// The optimal estimator from `start` over the data `job` keeps (or, for a model whose
    /// refit the outliers still pull under the kernel, over those that are inliers of
    /// `start`), with its kernel and noise level.
    fn refit(&self, start: &Self::Model, job: &RefitJob<Self::Refine>) -> Result<Refit<Self>>;

    /// Data to drop after a refit with inliers `inliers` (the parallax gate of `F`), recorded
    /// in `report`: `None` when nothing is dropped (the default).
    fn reject(
        &self,
        _report: &mut Self::SearchReport,
        _model: &Self::Model,
        _inliers: &[bool],
        _sigma_px: f64,
    ) -> Result<Option<Vec<bool>>> {
        Ok(None)
    }

    /// Data to leave out of the first refit: by default what [`RobustAdapter::reject`] rejects
    /// of the search's consensus (`model`, `inliers`); `F` returns its search's own gate.
    fn search_rejections(
        &self,
        report: &mut Self::SearchReport,
        model: &Self::Model,
        inliers: &[bool],
        sigma_px: f64,
    ) -> Result<Vec<bool>> {
        Ok(self
            .reject(report, model, inliers, sigma_px)?
            .unwrap_or_else(|| vec![false; self.len()]))
    }

    /// The models the refit starts from, each refitted over the kept data, the lowest
    /// truncated cost `Σ_k min(e_k²/σ², t²)` winning: by default the search's model alone
    /// (the trifocal tensor starts from consistent fits to subsets instead).
    fn refit_starts(
        &self,
        outcome: &RobustOutcome<Self::Model>,
        _report: &Self::SearchReport,
        _sigma_px: f64,
        _search: &Self::Search,
        _refine: &Self::Refine,
    ) -> Vec<Self::Model> {
        vec![outcome.model.clone()]
    }
}

/// What the shared robust path found.
#[derive(Debug, Clone)]
pub struct RobustFit<M, F, R> {
    /// The model: the refit's, or the search's when the refit is off.
    pub model: M,
    /// The last refit (`None` when the refit is off).
    pub fit: Option<F>,
    /// The search.
    pub outcome: RobustOutcome<M>,
    /// The search's own report, with the rejections after the refits.
    pub report: R,
    /// Inliers of the returned model (`e²/σ² < t²` at the `σ` used, not rejected).
    pub inliers: Vec<bool>,
    /// `e²/σ²` of every datum under the returned model, at the `σ` used.
    pub residuals_sq: Vec<f64>,
    /// Data left out of the refit (rejected by the search or after a refit).
    pub rejected: Vec<bool>,
    /// The noise level of the last search and the refit: the caller's `σ`, or the first
    /// consensus' estimate ([`RobustAdapter::searches_at_consensus_noise`]).
    pub sigma_px: f64,
    /// Refits run.
    pub refits: usize,
    /// Iterations of the refinement over all refits.
    pub iterations: usize,
}

/// The total-distribution kernel (see the module documentation) for `r = dof`, an inlier
/// fraction, noise `sigma_px` and outliers over `extent_px`.
pub fn total_distribution_loss(
    dof: usize,
    inlier_fraction: f64,
    sigma_px: f64,
    extent_px: f64,
    threshold_quantile: f64,
) -> Loss {
    let t2 = chi2_quantile(dof, threshold_quantile);
    let eps = (1.0 - inlier_fraction).clamp(1e-3, 0.99);
    let r = dof as f64;
    let ratio = (sigma_px / extent_px.max(sigma_px)).powf(r);
    let beta = (2.0 * std::f64::consts::PI).powf(0.5 * r) * eps / (1.0 - eps) * ratio;
    Loss::TotalDistribution {
        beta: beta.clamp(1e-12, (-0.5 * t2).exp()),
    }
}

/// The noise level, relative to the data's extent, below which residuals are the rounding
/// errors of a double-precision fit (about `10⁻¹⁴` of the extent) rather than image noise:
/// [`robust_fit`] takes the consensus' noise level no lower, or exact data would get a
/// threshold their own rounding errors exceed.
const NOISE_FLOOR_OF_EXTENT: f64 = 1e-8;

/// Fixed-point iterations of [`consensus_sigma`] (it converges geometrically; 50 is far more
/// than the relative change of `1e-9` it stops at needs).
const SIGMA_ITERATIONS: usize = 50;

/// The noise level the residuals `e_k²` (px²) of a consensus say, for `r = dof`, of a model
/// with `model_dof` parameters `d` fitted to them: the `σ` at which the `m` values `e_k²/σ²`
/// below `t² = χ²_r(q)` sum to `(m − d/r)` times the mean of a `χ²_r` truncated at `t²`,
/// `r P_{r+2}(t²)/P_r(t²)`, by fixed-point iteration started from `sigma_px` (see the module
/// documentation). Needs at least `r + 2 + d/r` residuals below the threshold at every step,
/// else returns `sigma_px`.
pub fn consensus_sigma(
    residuals_px2: &[f64],
    dof: usize,
    model_dof: usize,
    sigma_px: f64,
    quantile: f64,
) -> f64 {
    let t2 = chi2_quantile(dof, quantile);
    let truncated_mean = dof as f64 * chi2_cdf(dof + 2, t2) / chi2_cdf(dof, t2);
    let absorbed = model_dof as f64 / dof as f64;
    let mut var = sigma_px * sigma_px;
    for _ in 0..SIGMA_ITERATIONS {
        let (mut sum, mut count) = (0.0, 0usize);
        for &e2 in residuals_px2 {
            if e2 < t2 * var {
                sum += e2;
                count += 1;
            }
        }
        if (count as f64) < (dof + 2) as f64 + absorbed {
            return sigma_px;
        }
        let next = (sum / (count as f64 - absorbed)) / truncated_mean;
        let converged = ((next - var) / var).abs() < 1e-9;
        var = next;
        if converged {
            break;
        }
    }
    var.sqrt()
}

/// The shared robust path at the caller's noise `sigma_px` with the options of `method`:
/// `adapter`'s search (twice when [`RobustAdapter::searches_at_consensus_noise`]: the second
/// at the first consensus' noise level), then (unless `method.refine` is `None`) the
/// M-estimator refit of its consensus over every datum the search kept, with the
/// total-distribution kernel, re-gated by the adapter for at most [`GATE_ROUNDS`] further
/// refits, from each of the adapter's starts, the lowest truncated cost winning (see the
/// module documentation).
///
/// Errors: those of the search, and of the refit when no start could be refitted.
pub fn robust_fit<A: RobustAdapter>(
    adapter: &A,
    sigma_px: f64,
    method: &RobustEstimation<A::Search, A::Refine>,
) -> Result<RobustFit<A::Model, A::Fit, A::SearchReport>> {
    let quantile = method.search.as_ref().threshold_quantile;
    let (mut outcome, mut report) = adapter.search(sigma_px, &method.search)?;
    let n = adapter.len();
    let dof = A::RESIDUAL_DOF;
    let mut sigma = sigma_px;
    let mut rejected =
        adapter.search_rejections(&mut report, &outcome.model, &outcome.inliers, sigma)?;
    if adapter.searches_at_consensus_noise() {
        let searched = adapter.residuals_px2(&outcome.model);
        let kept: Vec<f64> = (0..n)
            .filter(|&k| !rejected[k])
            .map(|k| searched[k])
            .collect();
        let floor = NOISE_FLOOR_OF_EXTENT * adapter.extent_px();
        sigma = consensus_sigma(&kept, dof, A::MODEL_DOF, sigma, quantile).max(floor);
        (outcome, report) = adapter.search(sigma, &method.search)?;
        rejected =
            adapter.search_rejections(&mut report, &outcome.model, &outcome.inliers, sigma)?;
    }
    let searched = adapter.residuals_px2(&outcome.model);
    let var = sigma * sigma;
    let Some(refine) = &method.refine else {
        return Ok(RobustFit {
            model: outcome.model.clone(),
            fit: None,
            inliers: outcome.inliers.clone(),
            residuals_sq: searched.iter().map(|e2| e2 / var).collect(),
            rejected,
            sigma_px: sigma,
            refits: 0,
            iterations: 0,
            outcome,
            report,
        });
    };
    let t2 = chi2_quantile(dof, quantile);
    let kept = rejected.iter().filter(|r| !**r).count();
    let kept_inliers = (0..n)
        .filter(|&k| !rejected[k] && searched[k] < t2 * sigma * sigma)
        .count();
    let loss = total_distribution_loss(
        dof,
        kept_inliers as f64 / kept.max(1) as f64,
        sigma,
        adapter.extent_px(),
        quantile,
    );
    let refit = |start: A::Model| -> Result<FitOf<A>> {
        let (mut report, mut rejected) = (report.clone(), rejected.clone());
        let (mut start, mut refits, mut iterations) = (start, 0, 0);
        loop {
            let keep: Vec<bool> = rejected.iter().map(|r| !r).collect();
            let job = RefitJob {
                keep: &keep,
                sigma_px: sigma,
                loss,
                threshold_sq: t2,
                options: refine,
            };
            let last = adapter.refit(&start, &job)?;
            refits += 1;
            iterations += last.iterations;
            // `e²/σ²` of every datum: the refit's for the kept ones (in their order), the
            // refitted model's for the others.
            let mut fitted = last.residuals_sq.iter();
            let residuals_sq: Vec<f64> = (0..n)
                .map(|k| match keep[k] {
                    true => fitted.next().copied().unwrap_or(f64::INFINITY),
                    false => adapter.residual_px2(&last.model, k) / var,
                })
                .collect();
            let inliers: Vec<bool> = (0..n).map(|k| keep[k] && residuals_sq[k] < t2).collect();
            let more = if refits <= GATE_ROUNDS {
                adapter.reject(&mut report, &last.model, &inliers, sigma)?
            } else {
                None
            };
            match more {
                Some(more) if (0..n).any(|k| more[k] && !rejected[k]) => {
                    for (r, m) in rejected.iter_mut().zip(&more) {
                        *r |= *m;
                    }
                    start = last.model;
                }
                _ => {
                    return Ok(RobustFit {
                        model: last.model,
                        fit: Some(last.fit),
                        outcome: outcome.clone(),
                        report,
                        inliers,
                        residuals_sq,
                        rejected,
                        sigma_px: sigma,
                        refits,
                        iterations,
                    })
                }
            }
        }
    };
    let truncated = |r: &FitOf<A>| -> f64 { r.residuals_sq.iter().map(|e| e.min(t2)).sum() };
    let mut best: Option<Result<FitOf<A>>> = None;
    for start in adapter.refit_starts(&outcome, &report, sigma, &method.search, refine) {
        let next = refit(start);
        best = match (best, next) {
            (Some(Ok(b)), Ok(r)) if truncated(&r) >= truncated(&b) => Some(Ok(b)),
            (Some(Ok(b)), Err(_)) => Some(Ok(b)),
            (_, next) => Some(next),
        };
    }
    best.unwrap_or_else(|| refit(outcome.model.clone()))
}

/// What [`robust_fit`] returns for the adapter `A`.
type FitOf<A> = RobustFit<
    <A as RobustAdapter>::Model,
    <A as RobustAdapter>::Fit,
    <A as RobustAdapter>::SearchReport,
>;

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal, Uniform};

    #[test]
    fn consensus_sigma_recovers_the_noise_above_the_given_level() {
        // 1000 Gaussian errors of σ = 0.77 px (e² = χ²₁ σ²) and 300 uniform outliers in
        // [−500, 500] px: from σ = 0.5 the estimate climbs to the true level, from σ = 1.5 it
        // descends to it. The relative error of a σ estimated from ~1000 residuals truncated
        // at 2.6 σ is ~3 %; allowed 9 % (three of those), with the outliers' small bias.
        for seed in 0..50u64 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let noise = Normal::new(0.0, 0.77).unwrap();
            let spread = Uniform::new(-500.0, 500.0).unwrap();
            let mut e2: Vec<f64> = (0..1000)
                .map(|_| {
                    let e: f64 = noise.sample(&mut rng);
                    e * e
                })
                .collect();
            e2.extend((0..300).map(|_| {
                let e: f64 = spread.sample(&mut rng);
                e * e
            }));
            for start in [0.5, 1.5] {
                let s = consensus_sigma(&e2, 1, 0, start, 0.99);
                assert!(
                    (s / 0.77 - 1.0).abs() < 0.09,
                    "seed {seed} from {start}: {s}"
                );
            }
        }
    }

    #[test]
    fn consensus_sigma_discounts_the_parameters_fitted_to_the_residuals() {
        // The residuals of a least-squares fit of d = 7 parameters to m = 25 Gaussian errors
        // of σ = 0.77 px, `(I − X (XᵀX)⁻¹ Xᵀ) ε` for a random design X: they sum to σ² (m − d)
        // on average, so the uncorrected estimate is low by √(18/25) ≈ 0.85 and the corrected
        // one is not. Over 200 seeds the mean ratio to σ is asserted within 3 % of 1 (its
        // standard error is ~1 %) and the uncorrected mean below 0.9.
        let (m, d, sigma) = (25, 7, 0.77);
        let (mut corrected, mut plain) = (Vec::new(), Vec::new());
        for seed in 0..200u64 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let unit = Normal::new(0.0, 1.0).unwrap();
            let x = nalgebra::DMatrix::from_fn(m, d, |_, _| unit.sample(&mut rng));
            let eps = nalgebra::DVector::from_fn(m, |_, _| sigma * unit.sample(&mut rng));
            let beta = (x.transpose() * &x)
                .lu()
                .solve(&(x.transpose() * &eps))
                .unwrap();
            let e2: Vec<f64> = (eps - &x * beta).iter().map(|e| e * e).collect();
            corrected.push(consensus_sigma(&e2, 1, d, 0.5, 0.99) / sigma);
            plain.push(consensus_sigma(&e2, 1, 0, 0.5, 0.99) / sigma);
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        assert!(
            (mean(&corrected) - 1.0).abs() < 0.03,
            "{}",
            mean(&corrected)
        );
        assert!(mean(&plain) < 0.9, "{}", mean(&plain));
    }

    #[test]
    fn total_distribution_kernel_saturates_at_the_threshold_at_most() {
        let t2 = chi2_quantile(2, 0.99);
        let Loss::TotalDistribution { beta } = total_distribution_loss(2, 0.7, 1.0, 1000.0, 0.99)
        else {
            panic!("not a total-distribution kernel");
        };
        // (2π) · (0.3/0.7) · 1e-6.
        let expected = 2.0 * std::f64::consts::PI * 0.3 / 0.7 * 1e-6;
        assert!((beta / expected - 1.0).abs() < 1e-12, "{beta}");
        let Loss::TotalDistribution { beta } = total_distribution_loss(2, 0.01, 1.0, 1.0, 0.99)
        else {
            panic!("not a total-distribution kernel");
        };
        assert_eq!(beta, (-0.5 * t2).exp());
    }
}
