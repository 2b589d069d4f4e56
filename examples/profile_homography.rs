//! Where the time of a robust homography goes (for `perf record`): `estimate_homography`
//! (robust) on one protocol-J plane, 100 points, 30 % outliers, in a loop.
//!
//! ```sh
//! cargo run --release --example profile_homography -- [--calls 2000]
//!     [--part all|search|reduced]
//! ```
//!
//! `all`: the public call; `search`: the public call without the refit; `reduced`: the public
//! call with the reduced (Sampson) refit.

use mvg::estimate::fundamental::OptimalMethod;
use mvg::estimate::robust::{ransac_homography, RobustOptions};
use mvg::estimate::{estimate_homography, HomographyMethod, RefineOptions, RobustEstimation};
use mvg::synth::protocol_j::{inject_outliers, trial, Geometry, Motion};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let get = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let calls: usize = get("--calls").map_or(2000, |v| v.parse().expect("--calls"));
    let part = get("--part").unwrap_or_else(|| "all".into());
    let t = trial(2, Geometry::Planar, Motion::Forward, 100, 1.0, 0).expect("scene");
    let mut noisy = t.noisy.clone();
    inject_outliers(&mut noisy, 0.3, 0);
    let probe =
        ransac_homography(&noisy[0], &noisy[1], 1.0, &RobustOptions::default()).expect("search");
    println!(
        "search: {} hypotheses, {} local optimizations, {} residual evaluations; {}",
        probe.trials, probe.local_optimizations, probe.residual_evaluations, probe.message
    );
    let refine = match part.as_str() {
        "search" => None,
        "reduced" => Some(RefineOptions {
            method: OptimalMethod::Reduced,
            ..RefineOptions::default()
        }),
        _ => Some(RefineOptions::default()),
    };
    let start = Instant::now();
    for seed in 0..calls as u64 {
        let method = HomographyMethod::Robust(RobustEstimation {
            search: RobustOptions {
                seed,
                ..RobustOptions::default()
            },
            refine,
        });
        estimate_homography(&noisy[0], &noisy[1], 1.0, &method).expect("estimate");
    }
    let per = start.elapsed().as_secs_f64() / calls as f64;
    println!("{part}: {:.1} µs per call", per * 1e6);
}
