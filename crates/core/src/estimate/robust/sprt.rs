//! Wald's sequential probability ratio test for model verification, after Matas & Chum,
//! *Randomized RANSAC with sequential probability ratio test* (ICCV 2005) and Chum & Matas,
//! *Optimal randomized RANSAC* (PAMI 2008), and the adaptive stopping rule that goes with it.
//!
//! Hypotheses: `H_g` "the model is good" (a point is consistent with probability `ε`) against
//! `H_b` "the model is bad" (probability `δ`). Points are checked in random order; after each
//! one the likelihood ratio `λ = p(data | H_b) / p(data | H_g)` is multiplied by `δ/ε` for a
//! consistent point and by `(1−δ)/(1−ε)` for an inconsistent one, and the model is rejected as
//! soon as `λ > A`. The optimal `A` solves `A = t_M C / m_S + 1 + ln A` with
//! `C = (1−δ) ln((1−δ)/(1−ε)) + δ ln(δ/ε)`, `t_M` the cost of fitting one minimal sample in
//! units of one residual evaluation and `m_S` the mean number of models per sample.

/// One designed test: its parameters and the per-point log-likelihood increments.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SprtTest {
    /// Inlier ratio assumed for a good model.
    pub epsilon: f64,
    /// Probability that a point is consistent with a bad model.
    pub delta: f64,
    /// Decision threshold `A` (`∞`: the test never rejects).
    pub a: f64,
    /// `ln(δ/ε)`, added for a consistent point.
    pub ln_consistent: f64,
    /// `ln((1−δ)/(1−ε))`, added for an inconsistent point.
    pub ln_inconsistent: f64,
    /// `ln A`.
    pub ln_a: f64,
}

impl SprtTest {
    /// The test that never rejects (SPRT switched off); its `A = ∞` gives the classical
    /// stopping rule in [`log_miss_probability`].
    pub(crate) fn never_reject() -> Self {
        Self {
            epsilon: 1.0,
            delta: 0.0,
            a: f64::INFINITY,
            ln_consistent: 0.0,
            ln_inconsistent: 0.0,
            ln_a: f64::INFINITY,
        }
    }

    /// The optimal test for `(ε, δ)`. When `ε ≤ δ` a good model cannot be told from a bad one
    /// by consistency counts, so the test degrades to [`SprtTest::never_reject`] rather than
    /// rejecting good models.
    pub(crate) fn design(
        epsilon: f64,
        delta: f64,
        model_cost: f64,
        models_per_sample: f64,
    ) -> Self {
        let epsilon = epsilon.clamp(1e-6, 1.0 - 1e-9);
        let delta = delta.clamp(1e-6, 1.0 - 1e-6);
        if epsilon <= delta * 1.05 {
            return Self::never_reject();
        }
        let c =
            (1.0 - delta) * ((1.0 - delta) / (1.0 - epsilon)).ln() + delta * (delta / epsilon).ln();
        let a0 = model_cost.max(1.0) * c / models_per_sample.max(1.0) + 1.0;
        let mut a = a0;
        for _ in 0..50 {
            let next = a0 + a.ln();
            if (next - a).abs() < 1e-12 * a {
                a = next;
                break;
            }
            a = next;
        }
        Self {
            epsilon,
            delta,
            a,
            ln_consistent: (delta / epsilon).ln(),
            ln_inconsistent: ((1.0 - delta) / (1.0 - epsilon)).ln(),
            ln_a: a.ln(),
        }
    }

    /// Probability `α ≈ 1/A` that the test rejects a good model (Wald's bound).
    pub(crate) fn false_rejection(&self) -> f64 {
        if self.a.is_finite() {
            1.0 / self.a
        } else {
            0.0
        }
    }
}

/// Probability that one minimal sample is all inliers when `inliers` of `n` data are:
/// `Π_{j<s} (I−j)/(n−j)` (sampling without replacement, exact for small `n`).
pub(crate) fn all_inlier_probability(inliers: usize, n: usize, s: usize) -> f64 {
    if inliers < s || n < s {
        return 0.0;
    }
    (0..s)
        .map(|j| (inliers - j) as f64 / (n - j) as f64)
        .product()
}

/// `ln η`, `η = Π_i (1 − P_g (1 − α_i))^{k_i}`: the probability that none of the `k_i`
/// samples verified with test `i` (false-rejection rate `α_i`) was an all-inlier sample that
/// passed. Stop once `η ≤ 1 − confidence`. With SPRT off (`α = 0`) this is the classical
/// `(1 − P_g)^k`.
pub(crate) fn log_miss_probability(history: &[(SprtTest, usize)], p_good: f64) -> f64 {
    history
        .iter()
        .map(|(test, k)| {
            let p = (p_good * (1.0 - test.false_rejection())).clamp(0.0, 1.0);
            if p >= 1.0 {
                f64::NEG_INFINITY
            } else {
                *k as f64 * (-p).ln_1p()
            }
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn threshold_solves_its_equation() {
        let t = SprtTest::design(0.5, 0.05, 200.0, 2.4);
        let c = 0.95 * (0.95f64 / 0.5).ln() + 0.05 * (0.05f64 / 0.5).ln();
        let rhs = 200.0 * c / 2.4 + 1.0 + t.a.ln();
        assert!((t.a - rhs).abs() < 1e-9 * t.a);
        assert!(t.a > 1.0 && t.false_rejection() < 1.0);
        assert!(t.ln_consistent < 0.0 && t.ln_inconsistent > 0.0);
    }

    #[test]
    fn indistinguishable_hypotheses_never_reject() {
        let t = SprtTest::design(0.05, 0.1, 200.0, 1.0);
        assert!(t.a.is_infinite());
        assert_eq!(t.false_rejection(), 0.0);
    }

    #[test]
    fn classical_stopping_rule_is_recovered() {
        // (1 − 0.5²)^k ≤ 0.001 needs k ≥ ln 0.001 / ln 0.75 = 24.01.
        let p = all_inlier_probability(500, 1000, 2);
        assert!((p - 0.5 * 499.0 / 999.0).abs() < 1e-15);
        let hist = [(SprtTest::never_reject(), 25usize)];
        assert!(log_miss_probability(&hist, 0.25) < 0.001f64.ln());
        let hist = [(SprtTest::never_reject(), 24usize)];
        assert!(log_miss_probability(&hist, 0.25) > 0.001f64.ln());
        // SPRT's false rejections require more samples.
        let t = SprtTest::design(0.5, 0.05, 10.0, 1.0);
        let hist = [(t, 25usize)];
        assert!(log_miss_probability(&hist, 0.25) > 0.001f64.ln());
        assert_eq!(all_inlier_probability(3, 10, 4), 0.0);
    }
}
