//! PROSAC's termination criteria (Chum & Matas, CVPR 2005, §2.2): stop when, for some size
//! `n*` of the top-ranked subset, the best model's support there is
//! - **non-random**: its `I_{n*}` inliers among the top `n*` points exceed what a wrong model
//!   would collect by chance with probability ≥ `ψ` (each of the `n* − m` points outside a
//!   sample is consistent with a wrong model with probability `β`, so the excess
//!   `I − m ~ Bin(n* − m, β)`), and
//! - **maximal**: the `k(n*)` samples already drawn from the top `n*` points make missing a
//!   better model there unlikely: `(1 − P_in)^{k(n*)} ≤ 1 − confidence` with
//!   `P_in = Π_{j<m} (I_{n*} − j)/(n* − j)`.

use super::sampling::ProsacSchedule;
use super::sprt::all_inlier_probability;

/// `ψ`, the accepted probability that a non-random-looking support is in fact random.
const PSI: f64 = 0.05;
/// `z` with `Φ(z) = 1 − ψ`, for the normal approximation of large binomials.
const Z_PSI: f64 = 1.644_853_626_951_472_2;

/// Smallest support `I` of a model from an `m`-sample in `n` points that a wrong model reaches
/// with probability `< ψ`: `m + min{k : P(Bin(n−m, β) ≥ k) < ψ}`.
pub(crate) fn non_random_support(n: usize, m: usize, beta: f64) -> usize {
    if n <= m {
        return n + 1;
    }
    m + binomial_upper_quantile(n - m, beta, PSI, Z_PSI)
}

/// `min{k : P(Bin(trials, p) ≥ k) < ψ}`, with `z` the standard normal `(1−ψ)`-quantile.
///
/// Exact summation of the binomial from `k = 0` while `(1−p)^trials` is representable;
/// beyond that the normal approximation with continuity correction (the binomial is then far
/// into its Gaussian regime).
pub(crate) fn binomial_upper_quantile(trials: usize, p: f64, psi: f64, z: f64) -> usize {
    let n = trials as f64;
    let p = p.clamp(1e-6, 0.5);
    let log_p0 = n * (-p).ln_1p();
    if log_p0 > -600.0 {
        let ratio = p / (1.0 - p);
        let mut pmf = log_p0.exp();
        let mut cdf = pmf;
        let mut k = 0usize;
        // The smallest k with P(K ≥ k) < ψ is one past the first k with P(K ≤ k) > 1 − ψ.
        while cdf <= 1.0 - psi && k < trials {
            pmf *= (n - k as f64) / (k as f64 + 1.0) * ratio;
            k += 1;
            cdf += pmf;
        }
        k + 1
    } else {
        let mean = n * p;
        let sd = (n * p * (1.0 - p)).sqrt();
        (mean + z * sd + 0.5).ceil() as usize
    }
}

/// The PROSAC stopping test for the current best model, precomputed when the best model
/// changes so that the per-hypothesis check is O(1).
#[derive(Debug, Clone)]
pub(crate) struct ProsacStop {
    /// `suffix_min[n]`: the fewest draws any valid `n* ≥ n` needs (`∞` if none is valid).
    suffix_min: Vec<f64>,
    /// Some valid `n*` smaller than the subset size at the update already had enough draws.
    frozen_satisfied: bool,
    /// `I_min(n)` for `n ≤ N` and the `β` it was computed with.
    min_support: Vec<usize>,
    min_support_beta: f64,
}

impl ProsacStop {
    /// A test that is never satisfied (no best model yet).
    pub(crate) fn new() -> Self {
        Self {
            suffix_min: Vec::new(),
            frozen_satisfied: false,
            min_support: Vec::new(),
            min_support_beta: f64::NAN,
        }
    }

    /// Recompute for a new best model with inlier mask `mask` (data order), found at draw `tau`
    /// whose subset size was `n_tau`; `beta` is the current estimate of the probability that a
    /// point is consistent with a wrong model.
    pub(crate) fn update(
        &mut self,
        schedule: &ProsacSchedule,
        mask: &[bool],
        beta: f64,
        confidence: f64,
        tau: usize,
        n_tau: usize,
    ) {
        let ranked = schedule.ranked();
        let big_n = ranked.len();
        let m = schedule.sample_size();
        let stale = !(self.min_support_beta.is_finite()
            && ((beta - self.min_support_beta) / self.min_support_beta).abs() < 0.1);
        if stale || self.min_support.len() != big_n + 1 {
            self.min_support = (0..=big_n)
                .map(|n| non_random_support(n, m, beta))
                .collect();
            self.min_support_beta = beta;
        }
        let log_miss = (1.0 - confidence).ln();
        let mut needed = vec![f64::INFINITY; big_n + 2];
        let mut inliers = 0usize;
        self.frozen_satisfied = false;
        for (pos, &idx) in ranked.iter().enumerate() {
            inliers += usize::from(mask[idx]);
            let n_star = pos + 1;
            if n_star < m || inliers < self.min_support[n_star] {
                continue;
            }
            let p_in = all_inlier_probability(inliers, n_star, m);
            let k_needed = if p_in >= 1.0 {
                0.0
            } else if p_in <= 0.0 {
                f64::INFINITY
            } else {
                log_miss / (-p_in).ln_1p()
            };
            needed[n_star] = k_needed;
            if n_star < n_tau && schedule.draws_within(n_star, tau, n_tau) as f64 >= k_needed {
                self.frozen_satisfied = true;
            }
        }
        for n in (0..=big_n).rev() {
            needed[n] = needed[n].min(needed[n + 1]);
        }
        needed.truncate(big_n + 1);
        self.suffix_min = needed;
    }

    /// Whether draw `tau`, made from a subset of size `n_tau`, ends the search.
    pub(crate) fn satisfied(&self, tau: usize, n_tau: usize) -> bool {
        self.frozen_satisfied || self.suffix_min.get(n_tau).is_some_and(|&k| tau as f64 >= k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_random_support_is_a_binomial_tail_quantile() {
        // Bin(3, 0.05): P(K ≥ 1) = 0.143, P(K ≥ 2) = 0.00725 → I_min = m + 2.
        assert_eq!(non_random_support(5, 2, 0.05), 4);
        // Large n: exact and normal approximations agree within one.
        let exact = non_random_support(5000, 7, 0.02);
        let mean = 4993.0 * 0.02;
        let sd = (4993.0f64 * 0.02 * 0.98).sqrt();
        let approx = 7.0 + mean + Z_PSI * sd;
        assert!((exact as f64 - approx).abs() < 2.5, "{exact} vs {approx}");
        assert_eq!(non_random_support(3, 3, 0.1), 4);
    }

    #[test]
    fn all_inlier_top_points_stop_immediately() {
        let scores: Vec<f64> = (0..50).map(|i| -(i as f64)).collect();
        let schedule = ProsacSchedule::new(&scores, 2, 1000);
        // The top 20 are inliers, the rest outliers.
        let mask: Vec<bool> = (0..50).map(|i| i < 20).collect();
        let mut stop = ProsacStop::new();
        stop.update(&schedule, &mask, 0.05, 0.999, 1, 2);
        assert!(stop.satisfied(1, 2));
        // Mostly-outlier top ranks give no early stop.
        let mask: Vec<bool> = (0..50).map(|i| i % 3 == 0).collect();
        stop.update(&schedule, &mask, 0.05, 0.999, 1, 2);
        assert!(!stop.satisfied(1, 2));
        assert!(stop.satisfied(100, 50));
    }
}
