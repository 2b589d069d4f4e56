//! Minimal-sample drawing: uniform (Floyd's algorithm) and PROSAC's progressive schedule
//! (Chum & Matas, *Matching with PROSAC — progressive sample consensus*, CVPR 2005).

use rand::RngExt;
use rand_chacha::ChaCha8Rng;

/// `s` distinct indices of `0..n`, uniform over the `C(n, s)` subsets, appended to `out`
/// (which is cleared first).
///
/// Floyd's algorithm: for `j = n−s … n−1` draw `t ∈ 0..=j` and take `t`, or `j` if `t` is
/// already taken. Exactly `s` draws, no rejection loop, which keeps the random stream
/// consumption fixed (one draw per element) — part of what makes runs reproducible.
pub(crate) fn draw_uniform(rng: &mut ChaCha8Rng, n: usize, s: usize, out: &mut Vec<usize>) {
    out.clear();
    debug_assert!(s <= n);
    for j in (n - s)..n {
        let t = rng.random_range(0..=j);
        if out.contains(&t) {
            out.push(j);
        } else {
            out.push(t);
        }
    }
}

/// PROSAC's progressive sampling schedule over data ranked by decreasing quality.
///
/// With `T_N` the number of draws after which PROSAC becomes plain RANSAC, the expected number
/// of samples from the top `n` points among `T_N` uniform draws is
/// `T_n = T_N C(n, m) / C(N, m)`, so `T_{n+1} = T_n (n+1)/(n+1−m)`, and the integer schedule
/// is `T'_m = 1`, `T'_{n+1} = T'_n + ⌈T_{n+1} − T_n⌉`.
/// Draw `t` (1-based) uses the subset of size `n_t = min{n ≥ m : T'_n ≥ t}`: the top `m`
/// points at `t = 1`, otherwise the `n_t`-th point plus `m − 1` points drawn uniformly from the
/// `n_t − 1` better ones; once `t > T'_N` draws are uniform over all data.
#[derive(Debug, Clone)]
pub(crate) struct ProsacSchedule {
    /// Data indices sorted best first.
    ranked: Vec<usize>,
    /// Minimal sample size `m`.
    m: usize,
    /// Current subset size `n_t`.
    n: usize,
    /// `T_n` (real-valued) for the current `n`.
    t_n: f64,
    /// `T'_k` for every `k ≤ n` reached so far (index `k`; entries below `m` unused).
    t_prime: Vec<usize>,
    /// Draws made so far.
    t: usize,
}

impl ProsacSchedule {
    /// A schedule over `scores` (higher = more likely an inlier; ties keep index order) for
    /// samples of size `m`, falling back to uniform sampling after about `growth_draws` draws.
    pub(crate) fn new(scores: &[f64], m: usize, growth_draws: usize) -> Self {
        let big_n = scores.len();
        let mut ranked: Vec<usize> = (0..big_n).collect();
        // A stable sort keeps ties in index order, so equal scores rank reproducibly.
        ranked.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]));
        let mut t_n = growth_draws.max(1) as f64;
        for i in 0..m {
            t_n *= (m - i) as f64 / (big_n - i) as f64;
        }
        let mut t_prime = vec![0; m + 1];
        t_prime[m] = 1;
        Self {
            ranked,
            m,
            n: m,
            t_n,
            t_prime,
            t: 0,
        }
    }

    /// Number of data.
    fn len(&self) -> usize {
        self.ranked.len()
    }

    /// Data indices ranked best first.
    pub(crate) fn ranked(&self) -> &[usize] {
        &self.ranked
    }

    /// The current subset size `n_t` (after the last draw).
    pub(crate) fn subset_size(&self) -> usize {
        self.n
    }

    /// Minimal sample size `m`.
    pub(crate) fn sample_size(&self) -> usize {
        self.m
    }

    /// Number of draws `k(n*, τ)` among the first `τ` that lie entirely in the top `n*`
    /// points, counting only the draws whose subset was inside it (`n_t ≤ n*`, i.e.
    /// `t ≤ T'_{n*}`); `n_tau` is the subset size of draw `τ`. Samples drawn ahead of `τ`
    /// (a batch is drawn before it is evaluated) do not change the answer.
    pub(crate) fn draws_within(&self, n_star: usize, tau: usize, n_tau: usize) -> usize {
        if n_star >= n_tau || n_star >= self.len() {
            tau
        } else if n_star < self.m {
            0
        } else {
            self.t_prime[n_star].min(tau)
        }
    }

    /// The next sample (data indices) into `out`.
    pub(crate) fn draw(&mut self, rng: &mut ChaCha8Rng, out: &mut Vec<usize>) {
        self.t += 1;
        let big_n = self.len();
        while self.n < big_n && self.t_prime[self.n] < self.t {
            let next_t_n = self.t_n * (self.n + 1) as f64 / (self.n + 1 - self.m) as f64;
            let step = (next_t_n - self.t_n).ceil().max(1.0) as usize;
            let next = self.t_prime[self.n].saturating_add(step);
            self.t_n = next_t_n;
            self.n += 1;
            self.t_prime.push(next);
        }
        out.clear();
        if self.n == self.m && self.t == 1 {
            out.extend_from_slice(&self.ranked[..self.m]);
        } else if self.t <= self.t_prime[self.n] && self.n > self.m {
            draw_uniform(rng, self.n - 1, self.m - 1, out);
            out.push(self.n - 1);
            for k in out.iter_mut() {
                *k = self.ranked[*k];
            }
        } else {
            draw_uniform(rng, big_n, self.m, out);
            for k in out.iter_mut() {
                *k = self.ranked[*k];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn uniform_samples_are_distinct_and_uniform() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut out = Vec::new();
        let mut counts = [0usize; 10];
        let draws = 20_000;
        for _ in 0..draws {
            draw_uniform(&mut rng, 10, 4, &mut out);
            assert_eq!(out.len(), 4);
            let mut s = out.clone();
            s.sort();
            s.dedup();
            assert_eq!(s.len(), 4, "repeated index in {out:?}");
            for &k in &out {
                counts[k] += 1;
            }
        }
        // Each index appears with probability 0.4 per draw: 8000 ± 3σ (σ ≈ 69).
        for c in counts {
            assert!((c as f64 - 8000.0).abs() < 250.0, "{counts:?}");
        }
        draw_uniform(&mut rng, 5, 5, &mut out);
        out.sort();
        assert_eq!(out, vec![0, 1, 2, 3, 4]);
    }

    #[test]
    fn prosac_starts_with_the_best_points_and_grows() {
        let scores: Vec<f64> = (0..100).map(|i| -(i as f64)).collect(); // index 0 best
        let mut p = ProsacSchedule::new(&scores, 3, 200_000);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut out = Vec::new();
        p.draw(&mut rng, &mut out);
        let mut first = out.clone();
        first.sort();
        assert_eq!(first, vec![0, 1, 2]);
        let mut last_n = p.subset_size();
        for _ in 0..500 {
            p.draw(&mut rng, &mut out);
            let n = p.subset_size();
            assert!(n >= last_n);
            // Every point of the sample is in the current subset, and the newest point is in.
            assert!(out.iter().all(|&k| k < n), "{out:?} outside top {n}");
            if n < 100 && p.t <= p.t_prime[n] {
                assert!(out.contains(&(n - 1)));
            }
            last_n = n;
        }
        assert_eq!(p.draws_within(3, 501, p.subset_size()), 1);
        assert_eq!(p.draws_within(100, 501, p.subset_size()), 501);
    }

    #[test]
    fn prosac_falls_back_to_uniform() {
        let scores = vec![1.0; 20];
        let mut p = ProsacSchedule::new(&scores, 2, 50);
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut out = Vec::new();
        for _ in 0..200 {
            p.draw(&mut rng, &mut out);
        }
        assert_eq!(p.subset_size(), 20);
        assert!(p.t > p.t_prime[20]);
    }
}
