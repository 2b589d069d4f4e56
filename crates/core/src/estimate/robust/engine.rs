//! The generic LO-MSAC engine: hypothesize from minimal samples, verify by MSAC with an
//! optional SPRT early exit, locally optimize every new best model that reaches data the best
//! does not explain, stop adaptively.
//!
//! Determinism: hypotheses are drawn in batches (of [`RobustOptions::batch_size`] after a
//! short ramp-up); batch `b`
//! draws all its samples from its own ChaCha8 stream `(seed, stream b)`, the batch is verified
//! in parallel (rayon), and the results are reduced **sequentially in hypothesis order** (a
//! strictly lower cost wins, so ties go to the lower index). The SPRT parameters are frozen
//! for the duration of a batch and redesigned between batches. Everything a thread computes
//! depends only on its hypothesis, so the result is bit-identical for any thread count.
//! Local optimization and degeneracy repairs draw from streams keyed by the hypothesis index.

use super::chi2::chi2_quantile;
use super::local::{inlier_mask, local_optimize, score, Scored};
use super::prosac::ProsacStop;
use super::sampling::{draw_uniform, ProsacSchedule};
use super::sprt::{all_inlier_probability, log_miss_probability, SprtTest};
use crate::error::{MvgError, Result};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

/// A robust estimation problem: data indexed `0..len()`, a minimal solver, a least-squares
/// solver and a residual.
///
/// Residuals are **squared and σ-normalized**: `residual_sq` returns `e²/σ²` with `e` the
/// geometric (or first-order geometric) error in pixels and `σ` the noise level the problem
/// was built for, so that for inliers it is approximately χ²-distributed with
/// `residual_dof()` degrees of freedom. The engine's inlier threshold is the χ² quantile.
pub trait RobustProblem: Sync {
    /// The estimated model.
    type Model: Clone + Send + Sync;

    /// Number of data (correspondences).
    fn len(&self) -> usize;

    /// True when there are no data.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Size `s` of a minimal sample (7 for F, 4 for H, 2 for a 2D line).
    fn sample_size(&self) -> usize;

    /// Every model the minimal solver finds for `sample` (`s` distinct indices), appended to
    /// `out` (empty on entry). No model means the sample was degenerate for the solver.
    fn fit_sample(&self, sample: &[usize], out: &mut Vec<Self::Model>);

    /// Least-squares fit to `inliers` (more than `s` indices), minimizing `Σ w_k e_k²` with
    /// `weights[k]` belonging to `inliers[k]` (all 1 when `None`). `None` when the fit is
    /// degenerate.
    fn fit_inliers(&self, inliers: &[usize], weights: Option<&[f64]>) -> Option<Self::Model>;

    /// `e²/σ²` of datum `index` under `model`.
    fn residual_sq(&self, model: &Self::Model, index: usize) -> f64;

    /// Codimension `r` of the model's variety in the data space (1 for F and for a 2D line,
    /// 2 for H): the χ²_r degrees of freedom of an inlier's `residual_sq`.
    fn residual_dof(&self) -> usize;

    /// Cheap checks that a sample cannot give a meaningful model (repeated or collinear
    /// points); such samples are skipped and counted as degenerate.
    fn sample_is_degenerate(&self, _sample: &[usize]) -> bool {
        false
    }

    /// A check run only when a model from `sample` becomes the best so far: `None` when the
    /// sample is fine; `Some(candidates)` when the sample is degenerate in a way visible only
    /// after fitting (DEGENSAC: ≥ 5 of 7 points of an F sample on one homography), with
    /// replacement models built from the whole data (plane and parallax). The engine scores
    /// them and keeps the best of `model` and the candidates. `threshold_sq` is the inlier
    /// threshold on `residual_sq`; `seed` seeds any randomness, so that repairs are
    /// reproducible.
    fn repair_degenerate_sample(
        &self,
        _sample: &[usize],
        _model: &Self::Model,
        _threshold_sq: f64,
        _seed: u64,
    ) -> Option<Vec<Self::Model>> {
        None
    }

    /// The minimizer of the squared residuals `Σ e_k²` over the inliers of `model` started
    /// from it, when [`RobustProblem::fit_inliers`] minimizes another error (an algebraic one)
    /// or ignores a constraint of the model; local optimization ends with it on its result.
    /// `inliers()` gives the inlier indices (a pass over the data, so a problem that does not
    /// polish never pays for it). `None` (the default) when there is nothing to refine, there
    /// are no more than `s` inliers, or the refinement failed.
    fn polish(
        &self,
        _model: &Self::Model,
        _inliers: &mut dyn FnMut() -> Vec<usize>,
    ) -> Option<Self::Model> {
        None
    }

    /// The cost `t_M` of one call to [`RobustProblem::fit_sample`] in units of one
    /// [`RobustProblem::residual_sq`] evaluation, used to design the SPRT.
    fn sample_cost(&self) -> f64 {
        100.0
    }

    /// What the model is called in error messages ("fundamental matrix").
    fn model_name(&self) -> &str {
        "model"
    }

    /// What the data are called in error messages ("correspondences").
    fn data_name(&self) -> &str {
        "data points"
    }
}

/// Options of [`lo_msac`] and of the adapters built on it.
///
/// The noise level `σ` is not an option of the search: it belongs to the data, and each
/// adapter takes it with them to normalize its residuals (the inlier threshold on the pixel
/// error is then `σ √(χ²_r(q))`).
#[derive(Debug, Clone, PartialEq)]
pub struct RobustOptions {
    /// Probability of having drawn at least one all-inlier sample when stopping (default 0.999).
    pub confidence: f64,
    /// Hard cap on the number of hypotheses (minimal samples, "trials"), default 10 000.
    pub max_trials: usize,
    /// Fewest hypotheses before the adaptive stopping rule may stop, default 8.
    pub min_trials: usize,
    /// Seed of every random stream (default 0).
    pub seed: u64,
    /// Local optimization of every new best drawn model (default on; see [`lo_msac`]).
    pub local_optimization: bool,
    /// SPRT early rejection of bad models (default on).
    pub sprt: bool,
    /// PROSAC: per-datum quality scores, higher = more likely an inlier (default `None`:
    /// uniform sampling).
    pub scores: Option<Vec<f64>>,
    /// Quantile `q` of χ²_r that sets the inlier threshold `t² = χ²_r(q)` (default 0.99).
    pub threshold_quantile: f64,
    /// Hypotheses drawn and verified together (default 64; the first batches are smaller,
    /// `min(batch_size, 8 · 2^b)` for batch `b`). The result does not depend on the thread
    /// count; it depends on the batch size only through when the SPRT is redesigned.
    pub batch_size: usize,
    /// Fewest inliers an accepted model needs (default `None`: `sample_size + 3`).
    pub min_inliers: Option<usize>,
}

impl Default for RobustOptions {
    fn default() -> Self {
        Self {
            confidence: 0.999,
            max_trials: 10_000,
            min_trials: 8,
            seed: 0,
            local_optimization: true,
            sprt: true,
            scores: None,
            threshold_quantile: 0.99,
            batch_size: 64,
            min_inliers: None,
        }
    }
}

impl RobustOptions {
    /// Check every option against `n` data.
    ///
    /// Errors ([`MvgError::InvalidInput`], naming the option): `confidence` or
    /// `threshold_quantile` outside `(0, 1)`, `max_trials` or `batch_size` zero, `scores` of
    /// the wrong length or not finite.
    pub fn validate(&self, n: usize) -> Result<()> {
        for (name, v) in [
            ("confidence", self.confidence),
            ("threshold_quantile", self.threshold_quantile),
        ] {
            if !(v > 0.0 && v < 1.0) {
                return Err(MvgError::argument(
                    name,
                    format!("must be in (0, 1), got {v}"),
                ));
            }
        }
        for (name, v) in [
            ("max_trials", self.max_trials),
            ("batch_size", self.batch_size),
        ] {
            if v == 0 {
                return Err(MvgError::argument(name, "must be at least 1"));
            }
        }
        if let Some(scores) = &self.scores {
            if scores.len() != n {
                return Err(MvgError::argument(
                    "scores",
                    format!("{} scores for {n} data; give one per datum", scores.len()),
                ));
            }
            if scores.iter().any(|s| !s.is_finite()) {
                return Err(MvgError::argument("scores", "every score must be finite"));
            }
        }
        Ok(())
    }
}

/// Why a robust search stopped (the counterpart of the solver's
/// [`crate::optimize::Termination`]; serialized in snake_case: `"confidence"`, `"prosac"`,
/// `"max_trials"`); [`RobustOutcome::message`] gives the figures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SearchTermination {
    /// The probability of having missed an all-inlier sample fell to `1 − confidence`.
    Confidence,
    /// PROSAC's maximality and non-randomness criteria held in the top-ranked data.
    Prosac,
    /// [`RobustOptions::max_trials`] hypotheses were drawn before either rule stopped.
    MaxTrials,
}

/// The result of a robust estimation.
///
/// Serialized (for reports) without the model and the inlier mask, which the estimators
/// report themselves; `inlier_count` is named `consensus_inliers` there.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobustOutcome<M> {
    /// The best model (after local optimization).
    #[serde(skip)]
    pub model: M,
    /// `inliers[i]`: datum `i` has `residual_sq < t²`.
    #[serde(skip)]
    pub inliers: Vec<bool>,
    /// Number of `true` entries of `inliers`.
    #[serde(rename = "consensus_inliers")]
    pub inlier_count: usize,
    /// MSAC cost `Σ_i min(e_i²/σ², t²)` of `model` (lower is better).
    pub score: f64,
    /// The inlier threshold `t² = χ²_r(q)` on `e²/σ²`.
    pub threshold_sq: f64,
    /// Hypotheses (minimal samples) drawn up to the stop, degenerate ones included.
    pub trials: usize,
    /// Models verified (a sample can give several, as the 7-point F does).
    pub models_evaluated: usize,
    /// Residual evaluations spent verifying hypotheses (SPRT or full MSAC passes).
    pub verification_evaluations: usize,
    /// All residual evaluations: verification, repairs and local optimization.
    pub residual_evaluations: usize,
    /// Samples skipped as degenerate (`sample_is_degenerate`, or no model from the solver).
    pub degenerate_samples: usize,
    /// Samples found degenerate after fitting and repaired (DEGENSAC).
    pub repaired_samples: usize,
    /// The returned model descends from a repair candidate (plane and parallax for F).
    pub model_from_repair: bool,
    /// Local optimizations run.
    pub local_optimizations: usize,
    /// Models rejected early by the SPRT.
    pub sprt_rejections: usize,
    /// Why the search stopped.
    pub termination: SearchTermination,
    /// The stopping rule's figures in words (the miss probability reached, the cap hit).
    pub message: String,
}

impl<M> RobustOutcome<M> {
    /// The same outcome with the model mapped (for example from standardized to pixel
    /// coordinates).
    pub fn map_model<N>(self, f: impl FnOnce(M) -> N) -> RobustOutcome<N> {
        RobustOutcome {
            model: f(self.model),
            inliers: self.inliers,
            inlier_count: self.inlier_count,
            score: self.score,
            threshold_sq: self.threshold_sq,
            trials: self.trials,
            models_evaluated: self.models_evaluated,
            verification_evaluations: self.verification_evaluations,
            residual_evaluations: self.residual_evaluations,
            degenerate_samples: self.degenerate_samples,
            repaired_samples: self.repaired_samples,
            model_from_repair: self.model_from_repair,
            local_optimizations: self.local_optimizations,
            sprt_rejections: self.sprt_rejections,
            termination: self.termination,
            message: self.message,
        }
    }

    /// Indices of the inliers.
    pub fn inlier_indices(&self) -> Vec<usize> {
        (0..self.inliers.len())
            .filter(|&i| self.inliers[i])
            .collect()
    }
}

/// Initial guess of `δ`, the probability that a datum is consistent with a wrong model, before
/// any wrong model has been seen.
const DELTA_INITIAL: f64 = 0.05;
/// Residual evaluations on wrong models needed before `δ` is estimated from them.
const DELTA_MIN_EVIDENCE: f64 = 200.0;
/// Stream-key salts separating the local-optimization, repair and ordering streams from the
/// sampling streams of one seed.
const SALT_LO: u64 = 0x4c4f_5f52_414e_5341;
const SALT_REPAIR: u64 = 0x4445_4745_4e53_4143;
const SALT_ORDER: u64 = 0x5350_5254_4f52_4445;
/// PROSAC's `T_N`: the draws after which its sampling is uniform over all data.
const PROSAC_GROWTH_DRAWS: usize = 200_000;

/// A drawn hypothesis: its sample, where its SPRT verification starts in the random order,
/// and (PROSAC) the size of the subset it was drawn from.
struct Hypothesis {
    sample: Vec<usize>,
    offset: usize,
    subset: usize,
}

/// Verification of one model.
struct Verified<M> {
    model: M,
    rejected: bool,
    cost: f64,
    inliers: usize,
    evaluated: usize,
}

/// Verification of one hypothesis (`None`: degenerate sample).
type HypothesisResult<M> = Option<Vec<Verified<M>>>;

/// The best model so far.
struct Best<M> {
    scored: Scored<M>,
    mask: Vec<bool>,
    from_repair: bool,
}

/// Counters reported in the outcome.
#[derive(Default)]
struct Counters {
    models_evaluated: usize,
    verification_evaluations: usize,
    residual_evaluations: usize,
    degenerate_samples: usize,
    repaired_samples: usize,
    local_optimizations: usize,
    sprt_rejections: usize,
}

/// Size of batch `b`: `min(batch_size, 8 · 2^b)`. The first batches are small because the
/// SPRT is frozen during a batch and can only be designed from a first best model after one.
fn batch_len(batch_size: usize, b: u64) -> usize {
    let growing = 8usize.checked_shl(b.min(40) as u32).unwrap_or(usize::MAX);
    batch_size.min(growing)
}

/// A SplitMix64 step: derives independent 64-bit seeds from (seed, salt, index).
fn mix(seed: u64, salt: u64, index: u64) -> u64 {
    let mut z = seed ^ salt ^ index.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The state of one search.
struct Search<'a, P: RobustProblem> {
    problem: &'a P,
    options: &'a RobustOptions,
    n: usize,
    s: usize,
    t2: f64,
    order: Vec<usize>,
    best: Option<Best<P::Model>>,
    /// Lowest truncated cost of a drawn (not yet optimized) model so far: a drawn model is
    /// optimized when it beats this, i.e. it is compared with the other drawn models, not
    /// with the optimized best (which a drawn model from a noisy minimal sample rarely beats,
    /// even in the basin of a better optimum), unless it explains nothing the best does not
    /// ([`Search::explains_nothing_new`]).
    best_drawn: f64,
    test: SprtTest,
    history: Vec<(SprtTest, usize)>,
    wrong_consistent: f64,
    wrong_evaluated: f64,
    models_fitted: f64,
    samples_fitted: f64,
    prosac: Option<(ProsacSchedule, ProsacStop)>,
    counters: Counters,
    epsilon_initial: f64,
}

impl<'a, P: RobustProblem> Search<'a, P> {
    fn new(problem: &'a P, options: &'a RobustOptions, t2: f64) -> Self {
        let n = problem.len();
        let s = problem.sample_size();
        let mut order_rng = ChaCha8Rng::seed_from_u64(mix(options.seed, SALT_ORDER, 0));
        let mut order: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            let j = order_rng.random_range(0..=i);
            order.swap(i, j);
        }
        // The smallest inlier ratio max_trials can cope with: a good model's ε is at least
        // this, so an SPRT designed with it will not reject good models.
        let eps_min = (1.0 - (1.0 - options.confidence).powf(1.0 / options.max_trials as f64))
            .powf(1.0 / s as f64);
        let epsilon_initial = eps_min.clamp(0.01, 0.5);
        let test = if options.sprt {
            SprtTest::design(epsilon_initial, DELTA_INITIAL, problem.sample_cost(), 1.0)
        } else {
            SprtTest::never_reject()
        };
        let prosac = options.scores.as_ref().map(|scores| {
            (
                ProsacSchedule::new(scores, s, PROSAC_GROWTH_DRAWS),
                ProsacStop::new(),
            )
        });
        Self {
            problem,
            options,
            n,
            s,
            t2,
            order,
            best: None,
            best_drawn: f64::INFINITY,
            test,
            history: vec![(test, 0)],
            wrong_consistent: 0.0,
            wrong_evaluated: 0.0,
            models_fitted: 0.0,
            samples_fitted: 0.0,
            prosac,
            counters: Counters::default(),
            epsilon_initial,
        }
    }

    /// Current estimate of `δ`.
    fn delta(&self) -> f64 {
        if self.wrong_evaluated < DELTA_MIN_EVIDENCE {
            DELTA_INITIAL
        } else {
            (self.wrong_consistent / self.wrong_evaluated).clamp(1e-4, 0.5)
        }
    }

    /// Draw batch `b` of `count` hypotheses from its own stream.
    fn draw_batch(&mut self, b: u64, count: usize) -> Vec<Hypothesis> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.options.seed);
        rng.set_stream(b);
        (0..count)
            .map(|_| {
                let mut sample = Vec::with_capacity(self.s);
                let subset = match &mut self.prosac {
                    Some((schedule, _)) => {
                        schedule.draw(&mut rng, &mut sample);
                        schedule.subset_size()
                    }
                    None => {
                        draw_uniform(&mut rng, self.n, self.s, &mut sample);
                        self.n
                    }
                };
                let offset = rng.random_range(0..self.n);
                Hypothesis {
                    sample,
                    offset,
                    subset,
                }
            })
            .collect()
    }

    /// Verify one model: SPRT in the random order from `offset` (when the test can reject),
    /// otherwise a plain MSAC pass.
    fn verify(&self, model: P::Model, offset: usize, test: &SprtTest) -> Verified<P::Model> {
        let (n, t2) = (self.n, self.t2);
        let (mut cost, mut inliers, mut ln_lambda) = (0.0, 0usize, 0.0);
        let can_reject = test.a.is_finite();
        for k in 0..n {
            let i = if can_reject {
                self.order[(offset + k) % n]
            } else {
                k
            };
            let r = self.problem.residual_sq(&model, i);
            if r < t2 {
                cost += r;
                inliers += 1;
                ln_lambda += test.ln_consistent;
            } else {
                cost += t2;
                ln_lambda += test.ln_inconsistent;
            }
            if can_reject && ln_lambda > test.ln_a {
                return Verified {
                    model,
                    rejected: true,
                    cost: f64::INFINITY,
                    inliers,
                    evaluated: k + 1,
                };
            }
        }
        Verified {
            model,
            rejected: false,
            cost,
            inliers,
            evaluated: n,
        }
    }

    /// Fit and verify one hypothesis (runs on a worker thread).
    fn evaluate(
        &self,
        h: &Hypothesis,
        buf: &mut Vec<P::Model>,
        test: &SprtTest,
    ) -> HypothesisResult<P::Model> {
        if self.problem.sample_is_degenerate(&h.sample) {
            return None;
        }
        buf.clear();
        self.problem.fit_sample(&h.sample, buf);
        if buf.is_empty() {
            return None;
        }
        Some(
            buf.drain(..)
                .map(|m| self.verify(m, h.offset, test))
                .collect(),
        )
    }

    /// A model from the sample of hypothesis `tau` (1-based) beat every model drawn before:
    /// repair it if its sample is degenerate, locally optimize it and every repair candidate,
    /// and make the one of lowest truncated cost after optimization the best if it beats the
    /// best. Candidates are compared after
    /// their local optimization, by the score the search minimizes: a repair that scores
    /// better as drawn can still lead to a worse optimum than the model it replaces.
    fn accept_new_best(&mut self, h: &Hypothesis, v: Verified<P::Model>, tau: usize) {
        let drawn = Scored {
            model: v.model,
            cost: v.cost,
            inliers: v.inliers,
        };
        let repair_seed = mix(self.options.seed, SALT_REPAIR, tau as u64);
        let repairs =
            self.problem
                .repair_degenerate_sample(&h.sample, &drawn.model, self.t2, repair_seed);
        let mut candidates = vec![(drawn, false)];
        if let Some(repairs) = repairs {
            self.counters.repaired_samples += 1;
            for m in repairs {
                let scored = score(
                    self.problem,
                    m,
                    self.t2,
                    &mut self.counters.residual_evaluations,
                );
                candidates.push((scored, true));
            }
        }
        let mut winner: Option<(Scored<P::Model>, bool)> = None;
        for (candidate, from_repair) in candidates {
            let candidate = self.optimize_locally(candidate, tau);
            if winner.as_ref().is_none_or(|(w, _)| candidate.cost < w.cost) {
                winner = Some((candidate, from_repair));
            }
        }
        let Some((candidate, from_repair)) = winner else {
            return;
        };
        if self
            .best
            .as_ref()
            .is_some_and(|b| b.scored.cost <= candidate.cost)
        {
            return;
        }
        let mask = inlier_mask(self.problem, &candidate.model, self.t2);
        self.counters.residual_evaluations += self.n;
        // PROSAC's non-randomness test takes the current `δ` as its `β`.
        let beta = self.delta();
        if let Some((schedule, stop)) = &mut self.prosac {
            stop.update(
                schedule,
                &mask,
                beta,
                self.options.confidence,
                tau,
                h.subset,
            );
        }
        self.best = Some(Best {
            scored: candidate,
            mask,
            from_repair,
        });
    }

    /// True when a drawn model of truncated cost `cost` scores no better than the best model
    /// and every datum it explains (`r < t²`) is an inlier of the best: it has found no
    /// support the best lacks, so its local optimization would refit a subset of the best's
    /// inliers and return to the best's basin. Such a model is not a new best: it is neither
    /// repaired nor optimized (only its cost raises the bar of later drawn models). Comparing
    /// drawn models with the optimized best instead would also pass over those that reach
    /// data the best does not explain, and miss better basins: on the real-pairs protocol
    /// (seeds 0–4) 20 cases above 1 px instead of 13. On a plane of 100 correspondences with
    /// 30 % outliers, 1 local optimization runs instead of 5. The test stops at the first such
    /// datum and evaluates only the best's outliers.
    fn explains_nothing_new(&mut self, model: &P::Model, cost: f64) -> bool {
        let Some(best) = &self.best else {
            return false;
        };
        if !self.options.local_optimization || cost < best.scored.cost {
            return false;
        }
        let mut evaluated = 0;
        let within = (0..self.n).filter(|&i| !best.mask[i]).all(|i| {
            evaluated += 1;
            self.problem.residual_sq(model, i) >= self.t2
        });
        self.counters.residual_evaluations += evaluated;
        within
    }

    /// Local optimization of a candidate (when enabled), from the stream of hypothesis `tau`.
    fn optimize_locally(&mut self, candidate: Scored<P::Model>, tau: usize) -> Scored<P::Model> {
        if !self.options.local_optimization {
            return candidate;
        }
        self.counters.local_optimizations += 1;
        let mut rng = ChaCha8Rng::seed_from_u64(mix(self.options.seed, SALT_LO, tau as u64));
        local_optimize(
            self.problem,
            candidate,
            self.t2,
            &mut rng,
            &mut self.counters.residual_evaluations,
        )
    }

    /// Reduce one verified hypothesis in order; returns whether the search should stop.
    fn reduce(&mut self, h: &Hypothesis, result: HypothesisResult<P::Model>, tau: usize) {
        if let Some(last) = self.history.last_mut() {
            last.1 += 1;
        }
        let Some(models) = result else {
            self.counters.degenerate_samples += 1;
            return;
        };
        self.samples_fitted += 1.0;
        self.models_fitted += models.len() as f64;
        for v in models {
            self.counters.models_evaluated += 1;
            self.counters.residual_evaluations += v.evaluated;
            self.counters.verification_evaluations += v.evaluated;
            if v.rejected {
                self.counters.sprt_rejections += 1;
                self.wrong_consistent += v.inliers as f64;
                self.wrong_evaluated += v.evaluated as f64;
                continue;
            }
            if v.cost < self.best_drawn {
                self.best_drawn = v.cost;
                if !self.explains_nothing_new(&v.model, v.cost) {
                    self.accept_new_best(h, v, tau);
                }
            } else if let Some(best) = &self.best {
                // Clearly wrong models tell how often a datum is consistent by chance.
                if 2 * v.inliers < best.scored.inliers {
                    self.wrong_consistent += v.inliers as f64;
                    self.wrong_evaluated += v.evaluated as f64;
                }
            }
        }
    }

    /// Why to stop after hypothesis `tau`, if at all.
    fn stop_reason(&self, tau: usize, subset: usize) -> Option<(SearchTermination, String)> {
        if let Some(best) = &self.best {
            if tau >= self.options.min_trials {
                let p_good = all_inlier_probability(best.scored.inliers, self.n, self.s);
                let log_miss = log_miss_probability(&self.history, p_good);
                if log_miss <= (1.0 - self.options.confidence).ln() {
                    return Some((
                        SearchTermination::Confidence,
                        format!(
                            "the probability of having missed an all-inlier sample is {:.2e} ≤ \
                             1 − {} after {tau} hypotheses (inlier ratio {:.3})",
                            log_miss.exp(),
                            self.options.confidence,
                            best.scored.inliers as f64 / self.n as f64
                        ),
                    ));
                }
                if let Some((_, stop)) = &self.prosac {
                    if stop.satisfied(tau, subset) {
                        return Some((
                            SearchTermination::Prosac,
                            format!(
                                "maximal and non-random support in the top-ranked data after \
                                 {tau} hypotheses"
                            ),
                        ));
                    }
                }
            }
        }
        if tau >= self.options.max_trials {
            return Some((
                SearchTermination::MaxTrials,
                format!(
                    "stopped at the cap of {} hypotheses before reaching confidence {}",
                    self.options.max_trials, self.options.confidence
                ),
            ));
        }
        None
    }

    /// Redesign the SPRT between batches when `ε` (new best) or `δ` (new evidence) moved.
    fn redesign_test(&mut self) {
        if !self.options.sprt {
            return;
        }
        let epsilon = self.best.as_ref().map_or(self.epsilon_initial, |b| {
            b.scored.inliers as f64 / self.n as f64
        });
        let delta = self.delta();
        let moved = (epsilon - self.test.epsilon).abs() > 1e-12
            || ((delta - self.test.delta) / self.test.delta).abs() > 0.05;
        if !moved {
            return;
        }
        // Models per fitted sample (the design takes at least 1).
        let models_per_sample = self.models_fitted / self.samples_fitted.max(1.0);
        let test = SprtTest::design(
            epsilon,
            delta,
            self.problem.sample_cost(),
            models_per_sample,
        );
        if test != self.test {
            self.test = test;
            self.history.push((test, 0));
        }
    }

    /// Run batches until a stopping rule fires; returns why, with its figures.
    fn run(&mut self) -> (SearchTermination, String) {
        let mut processed = 0usize;
        for b in 0u64.. {
            let count =
                batch_len(self.options.batch_size, b).min(self.options.max_trials - processed);
            let batch = self.draw_batch(b, count);
            let test = self.test;
            let this = &*self;
            let results: Vec<HypothesisResult<P::Model>> = batch
                .par_iter()
                .map_init(Vec::new, |buf, h| this.evaluate(h, buf, &test))
                .collect();
            for (h, result) in batch.iter().zip(results) {
                processed += 1;
                self.reduce(h, result, processed);
                if let Some(reason) = self.stop_reason(processed, h.subset) {
                    return reason;
                }
            }
            self.redesign_test();
        }
        unreachable!("the loop ends at max_trials at the latest")
    }
}

/// Robust estimation by LO-MSAC: the model minimizing the truncated cost
/// `Σ_i min(e_i²/σ², t²)` with `t² = χ²_r(q)` (`r = residual_dof()`, `q =
/// options.threshold_quantile`), searched over models from random minimal samples.
///
/// - **Sampling**: uniform, or PROSAC's progressive schedule over `options.scores`.
/// - **Verification**: MSAC, with Wald's SPRT early rejection when `options.sprt`; `ε` is the
///   best model's inlier ratio, `δ` the consistency rate measured on rejected and clearly
///   worse models (a simplification of Chum–Matas, who use rejected models only).
/// - **Local optimization** (`options.local_optimization`) of every model that scores better
///   than all models drawn before it, unless it scores no better than the optimized best and
///   every datum it explains is an inlier of the best (its optimization would return to the
///   best's basin): IRLS with a shrinking threshold and an inner RANSAC on non-minimal inlier
///   subsets.
/// - **Stopping**: after `k_i` hypotheses under SPRT test `i` (false-rejection rate
///   `α_i = 1/A_i`), stop when `Π_i (1 − P_g (1 − α_i))^{k_i} ≤ 1 − confidence`, with
///   `P_g = Π_{j<s} (I−j)/(N−j)` from the best model's `I` inliers (the classical
///   `log(1−p)/log(1−ε^s)` when SPRT is off); with PROSAC also by its maximality and
///   non-randomness criteria (`β` = the current `δ`, `ψ = 0.05`; the maximality test there
///   ignores the SPRT's false rejections, a simplification); always at `max_trials`.
/// - **Batches**: the SPRT is redesigned only between batches (the reduction inside a batch is
///   sequential and exact otherwise), and hypotheses drawn past the stopping one in the last
///   batch are discarded uncounted.
///
/// The result depends only on the data, the options and the seed — not on the thread count.
///
/// Errors: [`MvgError::InvalidInput`] for invalid options ([`RobustOptions::validate`]) or a
/// problem with `sample_size() == 0`; [`MvgError::Degenerate`] when there are fewer data than
/// a minimal sample, or when no model is supported by at least `min_inliers`
/// (`sample_size + 3` by default) data.
pub fn lo_msac<P: RobustProblem>(
    problem: &P,
    options: &RobustOptions,
) -> Result<RobustOutcome<P::Model>> {
    let n = problem.len();
    let s = problem.sample_size();
    options.validate(n)?;
    if s == 0 || problem.residual_dof() == 0 {
        return Err(MvgError::argument(
            "problem",
            "the minimal sample size and the residual dof must be at least 1",
        ));
    }
    let min_inliers = options.min_inliers.unwrap_or(s + 3).max(s + 1);
    if n < s {
        return Err(MvgError::degenerate(
            format!(
                "{n} {} are fewer than the {s} a minimal sample of a {} needs",
                problem.data_name(),
                problem.model_name()
            ),
            format!(
                "provide at least {min_inliers} {} (many more when there are outliers)",
                problem.data_name()
            ),
        ));
    }
    let t2 = chi2_quantile(problem.residual_dof(), options.threshold_quantile);
    let mut search = Search::new(problem, options, t2);
    let (termination, message) = search.run();
    let trials = search.history.iter().map(|(_, k)| k).sum();
    let counters = search.counters;
    let best_support = search.best.as_ref().map_or(0, |b| b.scored.inliers);
    let best = match search.best {
        Some(best) if best.scored.inliers >= min_inliers => best,
        _ => {
            return Err(MvgError::degenerate(
                format!(
                    "no {} is supported by more than {best_support} of {n} {} (at least \
                     {min_inliers} needed) after {trials} hypotheses",
                    problem.model_name(),
                    problem.data_name()
                ),
                format!(
                    "use a larger noise level σ or threshold (now the χ² quantile {}), more \
                     {}, or data with fewer outliers",
                    options.threshold_quantile,
                    problem.data_name()
                ),
            ));
        }
    };
    Ok(RobustOutcome {
        inlier_count: best.scored.inliers,
        score: best.scored.cost,
        model: best.scored.model,
        inliers: best.mask,
        threshold_sq: t2,
        trials,
        models_evaluated: counters.models_evaluated,
        verification_evaluations: counters.verification_evaluations,
        residual_evaluations: counters.residual_evaluations,
        degenerate_samples: counters.degenerate_samples,
        repaired_samples: counters.repaired_samples,
        model_from_repair: best.from_repair,
        local_optimizations: counters.local_optimizations,
        sprt_rejections: counters.sprt_rejections,
        termination,
        message,
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::geom::Vec2;
    use crate::testing::{same_for_thread_counts, THREAD_COUNTS};

    /// A 2D line `a x + b y + c = 0` with `a² + b² = 1` (so `a x + b y + c` is a distance).
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub(crate) struct Line {
        pub a: f64,
        pub b: f64,
        pub c: f64,
    }

    impl Line {
        fn through(p: &Vec2, q: &Vec2) -> Option<Line> {
            let d = q - p;
            let len = d.norm();
            if len < 1e-12 {
                return None;
            }
            let (a, b) = (-d.y / len, d.x / len);
            Some(Line {
                a,
                b,
                c: -(a * p.x + b * p.y),
            })
        }

        fn distance(&self, p: &Vec2) -> f64 {
            self.a * p.x + self.b * p.y + self.c
        }

        /// Angle between the normals (rad) and offset difference at `at`.
        fn differs_from(&self, other: &Line, at: &Vec2) -> (f64, f64) {
            let dot = (self.a * other.a + self.b * other.b).abs().min(1.0);
            let sign = (self.a * other.a + self.b * other.b).signum();
            (
                dot.acos(),
                (self.distance(at) - sign * other.distance(at)).abs(),
            )
        }
    }

    /// Weighted total least squares: the line through the weighted centroid along the
    /// principal direction.
    fn fit_line(points: &[Vec2], idx: &[usize], w: Option<&[f64]>) -> Option<Line> {
        let weight = |k: usize| w.map_or(1.0, |w| w[k]);
        let total: f64 = (0..idx.len()).map(weight).sum();
        if idx.len() < 2 || total <= 0.0 {
            return None;
        }
        let c = idx
            .iter()
            .enumerate()
            .fold(Vec2::zeros(), |acc, (k, &i)| acc + points[i] * weight(k))
            / total;
        let mut m = nalgebra::Matrix2::<f64>::zeros();
        for (k, &i) in idx.iter().enumerate() {
            let d = points[i] - c;
            m += d * d.transpose() * weight(k);
        }
        let eig = m.symmetric_eigen();
        let k = if eig.eigenvalues[0] < eig.eigenvalues[1] {
            0
        } else {
            1
        };
        let nrm = eig.eigenvectors.column(k);
        Some(Line {
            a: nrm[0],
            b: nrm[1],
            c: -(nrm[0] * c.x + nrm[1] * c.y),
        })
    }

    pub(crate) struct LineProblem {
        pub points: Vec<Vec2>,
        pub sigma: f64,
    }

    impl RobustProblem for LineProblem {
        type Model = Line;
        fn len(&self) -> usize {
            self.points.len()
        }
        fn sample_size(&self) -> usize {
            2
        }
        fn fit_sample(&self, sample: &[usize], out: &mut Vec<Line>) {
            out.extend(Line::through(
                &self.points[sample[0]],
                &self.points[sample[1]],
            ));
        }
        fn fit_inliers(&self, inliers: &[usize], weights: Option<&[f64]>) -> Option<Line> {
            fit_line(&self.points, inliers, weights)
        }
        fn residual_sq(&self, m: &Line, i: usize) -> f64 {
            (m.distance(&self.points[i]) / self.sigma).powi(2)
        }
        fn residual_dof(&self) -> usize {
            1
        }
        fn sample_is_degenerate(&self, s: &[usize]) -> bool {
            (self.points[s[0]] - self.points[s[1]]).norm() < 1e-9
        }
        fn sample_cost(&self) -> f64 {
            5.0
        }
        fn model_name(&self) -> &str {
            "line"
        }
        fn data_name(&self) -> &str {
            "points"
        }
    }

    /// `n` points, a fraction `outliers` of them uniform in `[−100, 100]²` but at least 6σ
    /// from the true line `y = 0.3 x + 5`; inliers uniform along it in `x ∈ [−100, 100]` with
    /// Gaussian noise σ on both coordinates. Returns the points, the true line and the labels.
    pub(crate) fn line_scene(
        n: usize,
        outliers: f64,
        sigma: f64,
        seed: u64,
    ) -> (Vec<Vec2>, Line, Vec<bool>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let truth = Line::through(&Vec2::new(0.0, 5.0), &Vec2::new(10.0, 8.0)).unwrap();
        let n_out = (outliers * n as f64).round() as usize;
        let normal = rand_distr::Normal::new(0.0, sigma).unwrap();
        let mut pts = Vec::with_capacity(n);
        let mut labels = Vec::with_capacity(n);
        for i in 0..n {
            if i % n.max(1) < n - n_out {
                let x: f64 = rng.random_range(-100.0..100.0);
                let p = Vec2::new(x, 0.3 * x + 5.0);
                pts.push(p + Vec2::new(rng.sample(normal), rng.sample(normal)));
                labels.push(true);
            } else {
                loop {
                    let p = Vec2::new(
                        rng.random_range(-100.0..100.0),
                        rng.random_range(-100.0..100.0),
                    );
                    if truth.distance(&p).abs() > 6.0 * sigma {
                        pts.push(p);
                        break;
                    }
                }
                labels.push(false);
            }
        }
        // Interleave labels by a seeded shuffle so that outliers are not all at the end.
        let mut perm: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            let j = rng.random_range(0..=i);
            perm.swap(i, j);
        }
        let pts = perm.iter().map(|&i| pts[i]).collect();
        let labels = perm.iter().map(|&i| labels[i]).collect();
        (pts, truth, labels)
    }

    fn precision_recall(mask: &[bool], labels: &[bool]) -> (f64, f64) {
        let tp = mask.iter().zip(labels).filter(|(m, l)| **m && **l).count() as f64;
        let found = mask.iter().filter(|m| **m).count() as f64;
        let truth = labels.iter().filter(|l| **l).count() as f64;
        (tp / found, tp / truth)
    }

    #[test]
    fn recovers_line_and_inliers_at_30_and_50_percent_outliers() {
        for (outliers, seed) in [(0.3, 11u64), (0.5, 12)] {
            let (points, truth, labels) = line_scene(400, outliers, 1.0, seed);
            let problem = LineProblem { points, sigma: 1.0 };
            let out = lo_msac(&problem, &RobustOptions::default()).unwrap();
            let (precision, recall) = precision_recall(&out.inliers, &labels);
            assert!(
                precision >= 0.99 && recall >= 0.97,
                "{outliers}: p {precision} r {recall}"
            );
            // The outlier-free fit to the true inliers is what a perfect search would give.
            let clean: Vec<usize> = (0..labels.len()).filter(|&i| labels[i]).collect();
            let reference = fit_line(&problem.points, &clean, None).unwrap();
            let (angle, offset) = out.model.differs_from(&reference, &Vec2::zeros());
            assert!(
                angle < 1e-3 && offset < 0.1,
                "{outliers}: vs clean fit {angle} {offset}"
            );
            let (angle, offset) = out.model.differs_from(&truth, &Vec2::zeros());
            assert!(
                angle < 5e-3 && offset < 0.5,
                "{outliers}: vs truth {angle} {offset}"
            );
            assert_eq!(out.inlier_count, out.inliers.iter().filter(|m| **m).count());
            assert_eq!(
                out.termination,
                SearchTermination::Confidence,
                "{}",
                out.message
            );
            assert!(out.local_optimizations >= 1);
            // The truncated cost of the returned model is what its residuals give.
            let cost: f64 = (0..problem.len())
                .map(|i| problem.residual_sq(&out.model, i).min(out.threshold_sq))
                .sum();
            assert!((cost - out.score).abs() < 1e-9 * cost);
        }
    }

    /// The default search of `problem` with the SPRT on and off.
    fn searches_with_and_without_sprt(
        problem: LineProblem,
    ) -> (RobustOutcome<Line>, RobustOutcome<Line>) {
        let search = |sprt| {
            let options = RobustOptions {
                sprt,
                ..RobustOptions::default()
            };
            lo_msac(&problem, &options).unwrap()
        };
        (search(true), search(false))
    }

    #[test]
    fn sprt_on_and_off_agree_on_easy_data() {
        let (points, _, _) = line_scene(500, 0.3, 1.0, 22);
        let (on, off) = searches_with_and_without_sprt(LineProblem { points, sigma: 1.0 });
        assert_eq!(on.inliers, off.inliers);
        let (angle, offset) = on.model.differs_from(&off.model, &Vec2::zeros());
        assert!(angle < 1e-4 && offset < 1e-2, "{angle} {offset}");
    }

    #[test]
    fn sprt_keeps_the_inliers_and_saves_verification() {
        let (points, _, labels) = line_scene(2000, 0.7, 1.0, 21);
        let (on, off) = searches_with_and_without_sprt(LineProblem { points, sigma: 1.0 });
        assert_eq!(off.sprt_rejections, 0);
        assert!(on.sprt_rejections > 0);
        let differing = on
            .inliers
            .iter()
            .zip(&off.inliers)
            .filter(|(a, b)| a != b)
            .count();
        assert!(differing <= 2, "{differing} inlier labels differ");
        let (precision, recall) = precision_recall(&on.inliers, &labels);
        assert!(precision >= 0.99 && recall >= 0.97);
        let per_model_on = on.verification_evaluations as f64 / on.models_evaluated as f64;
        let per_model_off = off.verification_evaluations as f64 / off.models_evaluated as f64;
        assert_eq!(per_model_off, 2000.0);
        assert!(
            on.verification_evaluations < off.verification_evaluations / 2,
            "SPRT {} ({per_model_on:.0}/model, {} models) vs {} ({} models)",
            on.verification_evaluations,
            on.models_evaluated,
            off.verification_evaluations,
            off.models_evaluated
        );
    }

    #[test]
    fn prosac_with_informative_scores_stops_sooner() {
        let (points, truth, labels) = line_scene(500, 0.7, 1.0, 31);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        // Overlapping score distributions: informative, not perfect.
        let scores: Vec<f64> = labels
            .iter()
            .map(|&inlier| {
                if inlier {
                    rng.random_range(0.3..1.0)
                } else {
                    rng.random_range(0.0..0.6)
                }
            })
            .collect();
        let problem = LineProblem { points, sigma: 1.0 };
        let plain = lo_msac(&problem, &RobustOptions::default()).unwrap();
        let prosac = lo_msac(
            &problem,
            &RobustOptions {
                scores: Some(scores),
                ..RobustOptions::default()
            },
        )
        .unwrap();
        for out in [&plain, &prosac] {
            let (angle, offset) = out.model.differs_from(&truth, &Vec2::zeros());
            assert!(angle < 5e-3 && offset < 0.5);
            let (precision, recall) = precision_recall(&out.inliers, &labels);
            assert!(precision >= 0.99 && recall >= 0.97);
        }
        assert!(
            2 * prosac.trials <= plain.trials,
            "PROSAC {} ({}) vs uniform {} ({})",
            prosac.trials,
            prosac.message,
            plain.trials,
            plain.message
        );
    }

    #[test]
    fn result_does_not_depend_on_thread_count() {
        let (points, _, _) = line_scene(3000, 0.85, 1.0, 41);
        let problem = LineProblem { points, sigma: 1.0 };
        let scores: Vec<f64> = (0..3000).map(|i| ((i * 7919) % 1000) as f64).collect();
        for options in [
            RobustOptions::default(),
            RobustOptions {
                scores: Some(scores),
                seed: 9,
                ..RobustOptions::default()
            },
        ] {
            let one =
                same_for_thread_counts(&THREAD_COUNTS, || lo_msac(&problem, &options).unwrap());
            assert!(one.trials > options.batch_size, "want several batches");
        }
    }

    #[test]
    fn same_seed_same_result_other_seed_same_answer() {
        let (points, truth, _) = line_scene(300, 0.4, 1.0, 51);
        let problem = LineProblem { points, sigma: 1.0 };
        let opts = |seed| RobustOptions {
            seed,
            ..RobustOptions::default()
        };
        let a = lo_msac(&problem, &opts(3)).unwrap();
        assert_eq!(a, lo_msac(&problem, &opts(3)).unwrap());
        let b = lo_msac(&problem, &opts(4)).unwrap();
        for out in [&a, &b] {
            let (angle, offset) = out.model.differs_from(&truth, &Vec2::zeros());
            assert!(angle < 5e-3 && offset < 0.5);
        }
        let differing = a
            .inliers
            .iter()
            .zip(&b.inliers)
            .filter(|(x, y)| x != y)
            .count();
        assert!(differing <= 2);
    }

    #[test]
    fn degenerate_samples_are_skipped_and_counted() {
        // Five inlier positions, each repeated 20 times, and 20 outliers: about one sample in
        // eight pairs a point with a copy of itself.
        let (points, truth, labels) = line_scene(60, 0.5, 1.0, 61);
        let mut repeated: Vec<Vec2> = Vec::new();
        for (p, _) in points.iter().zip(&labels).filter(|(_, l)| **l).take(5) {
            repeated.extend(std::iter::repeat_n(*p, 20));
        }
        repeated.extend(
            points
                .iter()
                .zip(&labels)
                .filter(|(_, l)| !**l)
                .take(20)
                .map(|(p, _)| *p),
        );
        let problem = LineProblem {
            points: repeated,
            sigma: 1.0,
        };
        let opts = RobustOptions {
            min_trials: 200,
            ..RobustOptions::default()
        };
        let out = lo_msac(&problem, &opts).unwrap();
        assert!(out.degenerate_samples >= 10, "{}", out.degenerate_samples);
        assert_eq!(out.inlier_count, 100);
        let (angle, _) = out.model.differs_from(&truth, &Vec2::zeros());
        assert!(angle < 2e-2);
        // Only coincident points: every sample is degenerate, nothing is returned.
        let problem = LineProblem {
            points: vec![Vec2::new(1.0, 2.0); 20],
            sigma: 1.0,
        };
        let err = lo_msac(&problem, &RobustOptions::default()).unwrap_err();
        assert!(err.is_degenerate());
        assert!(
            err.to_string()
                .contains("no line is supported by more than 0 of 20 points"),
            "{err}"
        );
    }

    #[test]
    fn errors_name_the_problem() {
        let problem = LineProblem {
            points: vec![Vec2::new(1.0, 2.0)],
            sigma: 1.0,
        };
        let err = lo_msac(&problem, &RobustOptions::default()).unwrap_err();
        assert!(err.is_degenerate());
        assert!(
            err.to_string().contains("1 points are fewer than the 2"),
            "{err}"
        );
        // Pure clutter: no line has more than a handful of points.
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let points: Vec<Vec2> = (0..60)
            .map(|_| Vec2::new(rng.random_range(0.0..1000.0), rng.random_range(0.0..1000.0)))
            .collect();
        let problem = LineProblem {
            points,
            sigma: 0.01,
        };
        let opts = RobustOptions {
            min_inliers: Some(10),
            ..RobustOptions::default()
        };
        let err = lo_msac(&problem, &opts).unwrap_err();
        assert!(err.is_degenerate());
        let msg = err.to_string();
        assert!(
            msg.contains("of 60 points") && msg.contains("larger noise level"),
            "{msg}"
        );
        // Invalid options are input errors, not degeneracies.
        let problem = LineProblem {
            points: vec![Vec2::new(1.0, 2.0), Vec2::new(3.0, 2.0)],
            sigma: 1.0,
        };
        for bad in [
            RobustOptions {
                confidence: 1.0,
                ..RobustOptions::default()
            },
            RobustOptions {
                max_trials: 0,
                ..RobustOptions::default()
            },
            RobustOptions {
                batch_size: 0,
                ..RobustOptions::default()
            },
            RobustOptions {
                scores: Some(vec![1.0]),
                ..RobustOptions::default()
            },
        ] {
            let err = lo_msac(&problem, &bad).unwrap_err();
            assert!(!err.is_degenerate(), "{err}");
        }
    }

    /// A line problem whose "repair" replaces every best sample's model by a fixed one.
    struct RepairingLine {
        inner: LineProblem,
        replacement: Option<Line>,
    }

    impl RobustProblem for RepairingLine {
        type Model = Line;
        fn len(&self) -> usize {
            self.inner.len()
        }
        fn sample_size(&self) -> usize {
            2
        }
        fn fit_sample(&self, sample: &[usize], out: &mut Vec<Line>) {
            self.inner.fit_sample(sample, out)
        }
        fn fit_inliers(&self, inliers: &[usize], weights: Option<&[f64]>) -> Option<Line> {
            self.inner.fit_inliers(inliers, weights)
        }
        fn residual_sq(&self, m: &Line, i: usize) -> f64 {
            self.inner.residual_sq(m, i)
        }
        fn residual_dof(&self) -> usize {
            1
        }
        fn repair_degenerate_sample(
            &self,
            _: &[usize],
            _: &Line,
            _: f64,
            _: u64,
        ) -> Option<Vec<Line>> {
            Some(self.replacement.into_iter().collect())
        }
    }

    #[test]
    fn repairs_are_scored_and_recorded() {
        let (points, truth, _) = line_scene(200, 0.3, 1.0, 71);
        let no_lo = RobustOptions {
            local_optimization: false,
            ..RobustOptions::default()
        };
        // An empty repair keeps the sample's own model.
        let problem = RepairingLine {
            inner: LineProblem {
                points: points.clone(),
                sigma: 1.0,
            },
            replacement: None,
        };
        let out = lo_msac(&problem, &no_lo).unwrap();
        assert!(out.repaired_samples >= 1 && !out.model_from_repair);
        // The exact truth beats every model from a noisy sample.
        let problem = RepairingLine {
            inner: LineProblem { points, sigma: 1.0 },
            replacement: Some(truth),
        };
        let out = lo_msac(&problem, &no_lo).unwrap();
        assert!(out.model_from_repair);
        assert_eq!(out.model, truth);
        assert_eq!(out.local_optimizations, 0);
    }
}
