//! Scoring and local optimization (LO-RANSAC, after Chum, Matas & Kittler, DAGM 2003, and
//! Lebeda, Matas & Chum, *Fixing the locally optimized RANSAC*, BMVC 2012).
//!
//! Local optimization runs on every new best drawn model that reaches data the best does not
//! explain ([`lo_msac`](super::lo_msac)): iteratively reweighted least squares on
//! the data with a threshold shrinking from `m_θ t` to `t`, both from the model itself and
//! from the best of `INNER_ITERATIONS` (10) random non-minimal subsets of its inliers (the
//! "inner RANSAC").
//! A minimal sample carries its noise into the model; least squares on many inliers averages
//! it out, so the inlier set and hence the stopping estimate `ε` become accurate much earlier.

use super::engine::RobustProblem;
use super::sampling::draw_uniform;
use rand_chacha::ChaCha8Rng;

/// Threshold multiplier at the first reweighting step: the threshold shrinks from `3 t` to `t`.
const THRESHOLD_MULTIPLIER: f64 = 3.0;

/// Random non-minimal subsets of the inliers drawn per local optimization.
const INNER_ITERATIONS: usize = 10;

/// Reweighting steps of each least-squares refinement, the threshold shrinking at each.
const IRLS_STEPS: usize = 4;

/// A model with its MSAC cost `Σ min(r_i, t²)` and inlier count (`r_i < t²`).
#[derive(Debug, Clone)]
pub(crate) struct Scored<M> {
    pub model: M,
    pub cost: f64,
    pub inliers: usize,
}

/// Full MSAC evaluation of `model` on every datum; adds `N` to `evaluations`.
pub(crate) fn score<P: RobustProblem>(
    problem: &P,
    model: P::Model,
    t2: f64,
    evaluations: &mut usize,
) -> Scored<P::Model> {
    score_bounded(problem, model, t2, f64::INFINITY, None, evaluations)
}

/// MSAC evaluation of `model`, abandoned (cost `+∞`) as soon as the partial cost reaches
/// `bound` (the cost is a sum of non-negative terms, so such a model cannot score below
/// `bound`); the residuals are written to `residuals` when given (a full pass). Adds the
/// residuals evaluated to `evaluations`.
fn score_bounded<P: RobustProblem>(
    problem: &P,
    model: P::Model,
    t2: f64,
    bound: f64,
    mut residuals: Option<&mut Vec<f64>>,
    evaluations: &mut usize,
) -> Scored<P::Model> {
    let n = problem.len();
    let (mut cost, mut inliers) = (0.0, 0usize);
    if let Some(r) = residuals.as_deref_mut() {
        r.clear();
    }
    for i in 0..n {
        let r = problem.residual_sq(&model, i);
        if r < t2 {
            cost += r;
            inliers += 1;
        } else {
            // NaN residuals land here too: they count as outliers at the full truncated cost.
            cost += t2;
        }
        if let Some(out) = residuals.as_deref_mut() {
            out.push(r);
        } else if cost >= bound {
            *evaluations += i + 1;
            return Scored {
                model,
                cost: f64::INFINITY,
                inliers,
            };
        }
    }
    *evaluations += n;
    Scored {
        model,
        cost,
        inliers,
    }
}

/// Inlier mask `r_i < t²` of `model`.
pub(crate) fn inlier_mask<P: RobustProblem>(problem: &P, model: &P::Model, t2: f64) -> Vec<bool> {
    (0..problem.len())
        .map(|i| problem.residual_sq(model, i) < t2)
        .collect()
}

/// Iteratively reweighted least squares from `start`: at step `k` the threshold is
/// `θ_k = t (m_θ − (m_θ − 1) k/(K−1))`, the data with `r < θ_k²` are refitted with Tukey
/// weights `w = (1 − r/θ_k²)²` (which fade out points near the threshold, the likeliest
/// outliers), and every refit is scored at the final threshold. Returns the best scored model
/// found, or `None` when no refit succeeded or improved on `start_cost`.
pub(crate) fn reweighted_least_squares<P: RobustProblem>(
    problem: &P,
    start: &P::Model,
    start_cost: f64,
    t2: f64,
    evaluations: &mut usize,
) -> Option<Scored<P::Model>> {
    irls(problem, start, start_cost, t2, evaluations).map(|(best, _)| best)
}

/// [`reweighted_least_squares`], also returning the residuals of the model it returns. Each
/// refit's scoring pass keeps its residuals, which give the next step's weights.
fn irls<P: RobustProblem>(
    problem: &P,
    start: &P::Model,
    start_cost: f64,
    t2: f64,
    evaluations: &mut usize,
) -> Option<(Scored<P::Model>, Vec<f64>)> {
    let n = problem.len();
    let mut current: Vec<f64> = (0..n).map(|i| problem.residual_sq(start, i)).collect();
    *evaluations += n;
    let mut best: Option<(Scored<P::Model>, Vec<f64>)> = None;
    let (mut idx, mut weights, mut next) = (Vec::new(), Vec::new(), Vec::with_capacity(n));
    for k in 0..IRLS_STEPS {
        let multiplier = THRESHOLD_MULTIPLIER
            - (THRESHOLD_MULTIPLIER - 1.0) * k as f64 / (IRLS_STEPS - 1) as f64;
        let theta2 = t2 * multiplier * multiplier;
        idx.clear();
        weights.clear();
        for (i, &r) in current.iter().enumerate() {
            if r < theta2 {
                idx.push(i);
                let u = 1.0 - r / theta2;
                weights.push(u * u);
            }
        }
        if idx.len() <= problem.sample_size() {
            break;
        }
        let Some(refit) = problem.fit_inliers(&idx, Some(&weights)) else {
            break;
        };
        let scored = score_bounded(
            problem,
            refit,
            t2,
            f64::INFINITY,
            Some(&mut next),
            evaluations,
        );
        std::mem::swap(&mut current, &mut next);
        let bar = best.as_ref().map_or(start_cost, |b| b.0.cost);
        if scored.cost < bar {
            best = Some((scored, current.clone()));
        }
    }
    best
}

/// Local optimization of `start` (already scored): IRLS from it; then the inner RANSAC —
/// random subsets of its inliers of size `clamp(|I|/2, s+1, 4s)`, each fitted by least
/// squares and scored — and IRLS from the best inner model; last, the problem's
/// [`RobustProblem::polish`] on the inliers of the best so far. Returns the best of all (at
/// worst `start` itself). Only the winner of the inner RANSAC is reweighted: refining every inner
/// model would cost ~10× more residual evaluations for a marginal gain.
pub(crate) fn local_optimize<P: RobustProblem>(
    problem: &P,
    start: Scored<P::Model>,
    t2: f64,
    rng: &mut ChaCha8Rng,
    evaluations: &mut usize,
) -> Scored<P::Model> {
    let mut best = start;
    let inliers: Vec<usize> = match irls(problem, &best.model, best.cost, t2, evaluations) {
        Some((better, residuals)) => {
            best = better;
            (0..residuals.len())
                .filter(|&i| residuals[i] < t2)
                .collect()
        }
        None => {
            *evaluations += problem.len();
            let mask = inlier_mask(problem, &best.model, t2);
            (0..mask.len()).filter(|&i| mask[i]).collect()
        }
    };
    let s = problem.sample_size();
    let size = (inliers.len() / 2).clamp(s + 1, 4 * s);
    if inliers.len() < 2 * (s + 1) {
        return best;
    }
    let (mut pick, mut subset) = (Vec::new(), Vec::new());
    let mut inner_best: Option<Scored<P::Model>> = None;
    for _ in 0..INNER_ITERATIONS {
        draw_uniform(rng, inliers.len(), size, &mut pick);
        subset.clear();
        subset.extend(pick.iter().map(|&k| inliers[k]));
        subset.sort_unstable();
        let Some(model) = problem.fit_inliers(&subset, None) else {
            continue;
        };
        // Only a model scoring below the best inner one matters.
        let bound = inner_best.as_ref().map_or(f64::INFINITY, |b| b.cost);
        let scored = score_bounded(problem, model, t2, bound, None, evaluations);
        if inner_best.as_ref().is_none_or(|b| scored.cost < b.cost) {
            inner_best = Some(scored);
        }
    }
    if let Some(inner) = inner_best {
        let refined = reweighted_least_squares(problem, &inner.model, inner.cost, t2, evaluations);
        let candidate = refined.unwrap_or(inner);
        if candidate.cost < best.cost {
            best = candidate;
        }
    }
    let mut inliers_of_best = || {
        *evaluations += problem.len();
        let mask = inlier_mask(problem, &best.model, t2);
        (0..mask.len()).filter(|&i| mask[i]).collect()
    };
    if let Some(model) = problem.polish(&best.model, &mut inliers_of_best) {
        let polished = score(problem, model, t2, evaluations);
        if polished.cost < best.cost {
            best = polished;
        }
    }
    best
}
