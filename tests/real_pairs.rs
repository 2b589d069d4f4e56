//! Robust `F` on the real pairs (`mvg_suite::real_pairs`): every pair of views sharing at least
//! 30 tracks in the Oxford sets (111 pairs), 30 % of the view-`j` points replaced by uniform
//! pixels, five outlier draws per pair (555 cases), σ = 0.5 px, scored by the RMS Sampson
//! distance of the ground-truth correspondences from the estimate.
//!
//! Reference, PoseLib 2.0.5's `estimate_fundamental` at the same threshold (1.29 px) on the
//! same cases (`benches/peers_real_pairs.py --first-seed 100`): median 0.113 px, 9 of 555
//! cases above 1 px; OpenCV's USAC_MAGSAC: median 0.187 px, 19 above 1 px; the optimum on the
//! true inliers alone: 2 above 1 px. `estimate_fundamental`'s robust method (the shared robust
//! path, [`robust_fit`](mvg::estimate::robust::robust_fit) with the
//! [`FundamentalAdapter`](mvg::estimate::robust::FundamentalAdapter), default gate rules)
//! measured on these seeds: median 0.091 px, 99 % 1.536 px, 8 above 1 px. Asserted: a median
//! no worse than PoseLib's and at most 8 cases above 1 px. On two other ranges of seeds the
//! tail is lighter than PoseLib's too: 13 against 16 (seeds 0..5) and 8 against 12 (200..205).
//! What remains is on the small house pairs (30–43 tracks of which 9–13 are outliers), where
//! the truncated cost can prefer a wrong `F` that catches a few outliers over the one near the
//! truth.
//!
//! The data live outside the repository (`../shared/data` or `$MVG_DATA_DIR`): without them
//! the test is skipped with a message, except under `CI=true`, where it fails.

use mvg::estimate::estimate_fundamental;
use mvg::estimate::robust::GateRules;
use mvg_suite::real_pairs::real_pairs;
use mvg_suite::tables::{quantile, robust_fundamental};

/// Cases above 1 px of 555 allowed: the shared path's measured count (PoseLib: 9).
const MOST_ABOVE_1PX: usize = 8;
/// PoseLib's median RMS distance (px) on these cases.
const POSELIB_MEDIAN_PX: f64 = 0.113;
/// Pairs of the protocol at 30 shared tracks.
const PAIRS: usize = 111;

#[test]
fn robust_fundamental_on_the_real_pairs_beats_poselib_median_with_a_bounded_tail() {
    let Some(pairs) = real_pairs() else { return };
    assert_eq!(pairs.len(), PAIRS, "pairs sharing at least 30 tracks");
    let mut rms = Vec::new();
    for pair in &pairs {
        for seed in 100..105u64 {
            let xj = pair.contaminated(seed);
            let method = robust_fundamental(seed, GateRules::default());
            let fit = estimate_fundamental(&pair.xi, &xj, 0.5, &method)
                .unwrap_or_else(|e| panic!("{} seed {seed}: {e}", pair.name()));
            rms.push((pair.rms_sampson(&fit.model), pair.name(), seed));
        }
    }
    let values: Vec<f64> = rms.iter().map(|r| r.0).collect();
    let median = quantile(&values, 0.5);
    let above: Vec<_> = rms.iter().filter(|r| r.0 > 1.0).collect();
    println!(
        "median {median:.3} px, 99 % {:.3} px, {} of {} above 1 px: {above:?}",
        quantile(&values, 0.99),
        above.len(),
        values.len()
    );
    assert!(
        above.len() <= MOST_ABOVE_1PX,
        "{} cases above 1 px (at most {MOST_ABOVE_1PX}; PoseLib 9): {above:?}",
        above.len()
    );
    assert!(median <= POSELIB_MEDIAN_PX, "median {median:.4} px");
}
