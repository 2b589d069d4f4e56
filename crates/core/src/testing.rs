//! Helpers shared by the tests of this crate and of the whole-system suite (feature
//! `test-support`).
//!
//! - [`same_for_thread_counts`] runs a computation in fresh pools of several sizes and asserts
//!   that every run returns the same value: results must not depend on the thread count.
//! - [`assert_per_trial`] and [`assert_median_in`] state a statistical property over a sweep of
//!   seeded trials: each trial is bounded (a quantile or maximum against the maximum-likelihood
//!   floor, not a mean over trials), and a stated number of trials may exceed the bound. With a
//!   per-trial bound at the 0.999 quantile, 50–80 trials exceed it twice or more with a
//!   probability below 0.2 %, hence the usual "at most one failure".
//! - [`TestScene`], [`log_depth_error`], [`serial_chain_depths`] and [`factorized_reprojection_px`]
//!   build, start and score projective depths in the factorization tests and tables.

use crate::estimate::{estimate_fundamental, FundamentalMethod};
use crate::factorize::pairs::PairEstimator;
use crate::factorize::tree::{plan_links, LinkPlan, TreeOptions};
use crate::factorize::{
    balance_depths, chain_depths, chain_links, rank4_factorize, BalanceOptions, ChainPolicy,
    DepthLink, Rank4Method,
};
use crate::geom::{Mat34, Vec2, Vec4};
use crate::standardize::{hartley_of, homogeneous_in_frames, ImageTransform, StandardizedViews};
use crate::tracks::Tracks;
use faer::Mat;
use std::fmt::Debug;

/// The pool sizes thread-count tests use: one thread, an even and an odd split.
pub const THREAD_COUNTS: [usize; 3] = [1, 2, 3];

/// Runs `f` in a fresh rayon pool of each of `counts` threads, asserts that every result equals
/// the first, and returns it.
///
/// Compare floating-point results bit for bit by returning their bits (`f64::to_bits`), so that
/// a NaN compares equal to itself.
pub fn same_for_thread_counts<T, F>(counts: &[usize], f: F) -> T
where
    T: PartialEq + Debug + Send,
    F: Fn() -> T + Sync,
{
    assert!(!counts.is_empty(), "no thread counts given");
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a rayon pool")
            .install(&f)
    };
    let first = run(counts[0]);
    for &threads in &counts[1..] {
        let other = run(threads);
        assert!(
            other == first,
            "{threads} threads give another result than {}:\n{other:?}\nagainst\n{first:?}",
            counts[0]
        );
    }
    first
}

/// Asserts that at most `allowed_failures` of `values` exceed `bound` (a NaN counts as a
/// failure), naming `what` and the failing trials (their indices) in the panic message.
pub fn assert_per_trial(values: &[f64], bound: f64, allowed_failures: usize, what: &str) {
    assert!(!values.is_empty(), "{what}: no trials");
    println!(
        "{what}: max {:.4}, 0.9 quantile {:.4}, median {:.4} of {} trials (bound {bound:.4})",
        quantile(values, 1.0),
        quantile(values, 0.9),
        median(values),
        values.len()
    );
    let failing: Vec<(usize, f64)> = values
        .iter()
        .copied()
        .enumerate()
        .filter(|(_, v)| v.is_nan() || *v > bound)
        .collect();
    assert!(
        failing.len() <= allowed_failures,
        "{what}: {} of {} trials exceed {bound:.4} (at most {allowed_failures} may): \
         (trial, value) {failing:.4?}",
        failing.len(),
        values.len()
    );
}

/// Asserts that at most `allowed_failures` of `trials` are `false`, naming `what` and the
/// failing trials (their indices).
pub fn assert_count_failing(trials: &[bool], allowed_failures: usize, what: &str) {
    assert!(!trials.is_empty(), "{what}: no trials");
    let failing: Vec<usize> = (0..trials.len()).filter(|&i| !trials[i]).collect();
    assert!(
        failing.len() <= allowed_failures,
        "{what}: {} of {} trials fail (at most {allowed_failures} may): trials {failing:?}",
        failing.len(),
        trials.len()
    );
}

/// The `q`-quantile of `values` (`0 ≤ q ≤ 1`, nearest rank; NaN sorts last).
pub fn quantile(values: &[f64], q: f64) -> f64 {
    assert!(!values.is_empty(), "quantile of no values");
    assert!(
        (0.0..=1.0).contains(&q),
        "quantile level {q} outside [0, 1]"
    );
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let rank = (q * (sorted.len() - 1) as f64).round() as usize;
    sorted[rank]
}

/// The median of `values` (the 0.5 [`quantile`]).
pub fn median(values: &[f64]) -> f64 {
    quantile(values, 0.5)
}

/// Asserts that the median of `values` lies in `[lo, hi]`, naming `what`.
pub fn assert_median_in(values: &[f64], lo: f64, hi: f64, what: &str) {
    let m = median(values);
    println!("{what}: median {m:.4} (in [{lo:.4}, {hi:.4}])");
    assert!(
        (lo..=hi).contains(&m),
        "{what}: median {m:.4} of {} trials outside [{lo:.4}, {hi:.4}]",
        values.len()
    );
}

/// RMS of `log|est/truth|` after removing the best row and column offsets (the two-way
/// least-squares fit of a complete table: depths are defined up to a scale per view and per
/// point), and the number of entries whose sign disagrees with the row/column sign pattern of
/// the majority.
pub fn log_depth_error(est: &Mat<f64>, truth: &Mat<f64>) -> (f64, usize) {
    let (m, n) = est.shape();
    let r = Mat::from_fn(m, n, |i, p| est[(i, p)] / truth[(i, p)]);
    // Signs: a row sign times a column sign explains a consistent sign pattern.
    let row_sign: Vec<f64> = (0..m).map(|i| r[(i, 0)].signum()).collect();
    let col_sign: Vec<f64> = (0..n).map(|p| r[(0, p)].signum() * row_sign[0]).collect();
    let flips = (0..m)
        .flat_map(|i| (0..n).map(move |p| (i, p)))
        .filter(|&(i, p)| r[(i, p)].signum() != row_sign[i] * col_sign[p])
        .count();
    let l = Mat::from_fn(m, n, |i, p| r[(i, p)].abs().ln());
    let row_mean: Vec<f64> = (0..m).map(|i| l.row(i).sum() / n as f64).collect();
    let col_mean: Vec<f64> = (0..n).map(|p| l.col(p).sum() / m as f64).collect();
    let all = l.sum() / (m * n) as f64;
    let mut ss = 0.0;
    for i in 0..m {
        for p in 0..n {
            let e = l[(i, p)] - row_mean[i] - col_mean[p] + all;
            ss += e * e;
        }
    }
    ((ss / (m * n) as f64).sqrt(), flips)
}

/// Depths of the complete `tracks` chained along the serial chain `0 → 1 → …` of 8-point
/// fundamental matrices, estimated in pixels and carried into the frames of `views` (the
/// Sturm–Triggs start).
pub fn serial_chain_depths(tracks: &Tracks, views: &StandardizedViews) -> Mat<f64> {
    let px = tracks.complete_views().expect("complete tracks");
    let links: Vec<DepthLink> = chain_links(px.len(), ChainPolicy::Serial)
        .expect("at least two views")
        .into_iter()
        .map(|(i, j)| {
            let f = estimate_fundamental(&px[i], &px[j], 1.0, &FundamentalMethod::EightPoint)
                .expect("an 8-point fit")
                .model;
            let f_std = views.transforms[j].t_inv.transpose() * f * views.transforms[i].t_inv;
            DepthLink::from_fundamental(i, j, f_std).expect("a finite link")
        })
        .collect();
    chain_depths(&views.x, 0, &links)
        .expect("chained depths")
        .depths
}

/// True cameras and points of a scene with its measured pixels `[view][point]`.
pub struct TestScene {
    /// The true cameras.
    pub cams: Vec<Mat34>,
    /// The true points.
    pub points: Vec<Vec4>,
    /// The measured pixels, `pixels[i][p]` of point `p` in view `i`.
    pub pixels: Vec<Vec<Vec2>>,
}

impl TestScene {
    /// A synthetic scene with complete tracks, its measured pixels included.
    pub fn from_synth(s: &crate::synth::Scene) -> TestScene {
        TestScene {
            cams: s.projective_cameras(),
            points: s.homogeneous_points(),
            pixels: s.tracks.complete_views().expect("complete tracks"),
        }
    }

    /// Hartley transforms of every view.
    pub fn transforms(&self) -> Vec<ImageTransform> {
        self.pixels
            .iter()
            .map(|v| hartley_of(v).expect("non-degenerate view"))
            .collect()
    }

    /// The link plan of `policy` over the measured pixels in their Hartley frames: default
    /// tree options, 8-point pair fits.
    pub fn eight_point_plan(&self, policy: ChainPolicy) -> LinkPlan {
        let (est, tree) = (&PairEstimator::EightPoint, &TreeOptions::default());
        plan_links(&self.pixels, &self.transforms(), policy, tree, est).expect("a link plan")
    }

    /// True depths of the standardized points `T (u, v, 1)`: `(P_i X_p)_3`.
    pub fn true_depths(&self) -> Mat<f64> {
        Mat::from_fn(self.cams.len(), self.points.len(), |i, p| {
            (self.cams[i] * self.points[p]).z
        })
    }
}

/// Exact pixels of every point in every camera, `[view][point]`.
pub fn project(cams: &[Mat34], points: &[Vec4]) -> Vec<Vec<Vec2>> {
    cams.iter()
        .map(|p| {
            points
                .iter()
                .map(|x| {
                    let y = p * x;
                    Vec2::new(y.x / y.z, y.y / y.z)
                })
                .collect()
        })
        .collect()
}

/// Mean 2D reprojection error (px) of the rank-4 factorization of the balanced `depths` of
/// `s` in the frames `ts`, against the measured and against the noise-free pixels.
pub fn factorized_reprojection_px(
    s: &TestScene,
    ts: &[ImageTransform],
    depths: &Mat<f64>,
) -> (f64, f64) {
    let x = homogeneous_in_frames(&s.pixels, ts);
    let (m, n) = depths.shape();
    let mut lam = depths.clone();
    balance_depths(lam.as_mut(), &BalanceOptions::default()).expect("balanced depths");
    let w = Mat::from_fn(3 * m, n, |r, p| lam[(r / 3, p)] * x[r / 3][p][r % 3]);
    let f = rank4_factorize(w.as_ref(), Rank4Method::Svd).expect("rank 4");
    let clean = project(&s.cams, &s.points);
    let (mut meas, mut truth) = (0.0, 0.0);
    for i in 0..m {
        let p = Mat34::from_fn(|r, c| f.p[(3 * i + r, c)]);
        let back = ts[i].unstandardize_camera(&p);
        for (k, (seen, exact)) in s.pixels[i].iter().zip(&clean[i]).enumerate() {
            let y = back * Vec4::from_fn(|r, _| f.x[(r, k)]);
            let u = Vec2::new(y.x / y.z, y.y / y.z);
            meas += (u - seen).norm();
            truth += (u - exact).norm();
        }
    }
    (meas / (m * n) as f64, truth / (m * n) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::panic::catch_unwind;

    #[test]
    fn thread_count_helper_returns_the_common_result_and_catches_a_difference() {
        let sum = same_for_thread_counts(&THREAD_COUNTS, || {
            use rayon::prelude::*;
            (0..1000u64).into_par_iter().sum::<u64>()
        });
        assert_eq!(sum, 499_500);
        let differs =
            catch_unwind(|| same_for_thread_counts(&THREAD_COUNTS, rayon::current_num_threads));
        assert!(differs.is_err());
    }

    #[test]
    fn per_trial_bounds_count_failures_and_nan() {
        let v = [0.1, 0.2, 3.0, 0.4];
        assert_per_trial(&v, 1.0, 1, "v");
        assert!(catch_unwind(|| assert_per_trial(&v, 1.0, 0, "v")).is_err());
        assert!(catch_unwind(|| assert_per_trial(&[f64::NAN], 1.0, 0, "nan")).is_err());
        assert_count_failing(&[true, false, true], 1, "b");
        assert!(catch_unwind(|| assert_count_failing(&[false, false], 1, "b")).is_err());
    }

    #[test]
    fn quantiles_and_medians() {
        let v = [5.0, 1.0, 4.0, 2.0, 3.0];
        assert_eq!(median(&v), 3.0);
        assert_eq!(quantile(&v, 0.0), 1.0);
        assert_eq!(quantile(&v, 1.0), 5.0);
        assert_eq!(quantile(&v, 0.75), 4.0);
        assert_median_in(&v, 2.5, 3.5, "v");
        assert!(catch_unwind(|| assert_median_in(&v, 3.5, 4.0, "v")).is_err());
    }
}
