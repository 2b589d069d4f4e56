//! The parallax gate's rules compared on protocol-J scenes with outliers, on seeds the gate's
//! constants were never tuned on.
//!
//! ```sh
//! cargo run --release --example gate_sweep -- [--seeds 500] [--first-seed 1000000] [--n 200]
//!     [--outliers 0.3]
//! ```
//!
//! Scenes: [`mvg::synth::protocol_j::trial`] (two views, σ = 1 px) in the strong (depth volume)
//! and weak (plane with 1 % scatter) geometries, forward (epipoles inside the image) and
//! lateral (epipoles far outside) motion, with a fraction `--outliers` of the correspondences
//! having the point of one random view replaced by a point uniform in the image
//! ([`mvg::synth::protocol_j::inject_outliers`]). The tests and tables of the library use seeds
//! below 10⁴; the sweep starts at 10⁶.
//!
//! Every rule set runs the same estimator, `estimate_fundamental`'s robust method (the shared
//! robust path: LO-MSAC with DEGENSAC, then the total-distribution M-estimator refit), with the
//! parallax gate off, with the orientation (cheirality) test only, and with the depth and
//! relief rules (orientation, relative-depth band, relief; the default). Columns per rule set: inlier F1 of the returned
//! inliers against the true ones (mean and 1 % quantile), GFR/7 over the true inliers'
//! noise-free points (median, 90 % and 99 % quantiles), failures.

use mvg::estimate::estimate_fundamental;
use mvg::estimate::robust::GateRules;
use mvg::metrics::gfr_fundamental;
use mvg::synth::protocol_j::{inject_outliers, trial, Geometry, Motion};
use mvg_suite::tables::{numeric_flag, quantile, robust_fundamental};
use rayon::prelude::*;

/// Inlier F1 and GFR/7 of one trial, `None` when the estimator failed.
fn run(
    geometry: Geometry,
    motion: Motion,
    n: usize,
    outliers: f64,
    seed: u64,
    rules: GateRules,
) -> Option<(f64, f64)> {
    let t = trial(2, geometry, motion, n, 1.0, seed).ok()?;
    let mut noisy = t.noisy.clone();
    let truth = inject_outliers(&mut noisy, outliers, seed);
    let method = robust_fundamental(seed, rules);
    let est = estimate_fundamental(&noisy[0], &noisy[1], 1.0, &method).ok()?;
    let inliers = est.info.fit.inliers.as_ref()?;
    let tp = (0..n).filter(|&k| inliers[k] && truth[k]).count() as f64;
    let returned = inliers.iter().filter(|b| **b).count() as f64;
    let actual = truth.iter().filter(|b| **b).count() as f64;
    let f1 = 2.0 * tp / (returned + actual);
    let pick = |v: &[mvg::geom::Vec2]| -> Vec<mvg::geom::Vec2> {
        (0..n).filter(|&k| truth[k]).map(|k| v[k]).collect()
    };
    let gfr = gfr_fundamental(&est.model, &pick(&t.clean[0]), &pick(&t.clean[1]), 1.0) / 7.0;
    Some((f1, gfr))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seeds = numeric_flag(&args, "--seeds", 500.0) as u64;
    let first = numeric_flag(&args, "--first-seed", 1e6) as u64;
    let n = numeric_flag(&args, "--n", 200.0) as usize;
    let outliers = numeric_flag(&args, "--outliers", 0.3);
    println!(
        "n = {n}, {:.0} % outliers, seeds {first}..{}, {} threads",
        100.0 * outliers,
        first + seeds,
        rayon::current_num_threads()
    );
    println!(
        "| geometry | motion | gate | F1 mean | F1 1 % | GFR/7 median | GFR/7 90 % | GFR/7 99 % | fail |"
    );
    println!("|---|---|---|---:|---:|---:|---:|---:|---:|");
    for geometry in [Geometry::Strong, Geometry::Weak] {
        for motion in [Motion::Forward, Motion::Lateral] {
            for rules in [
                GateRules::Off,
                GateRules::Cheirality,
                GateRules::DepthAndRelief,
            ] {
                let results: Vec<Option<(f64, f64)>> = (first..first + seeds)
                    .into_par_iter()
                    .map(|seed| run(geometry, motion, n, outliers, seed, rules))
                    .collect();
                let ok: Vec<(f64, f64)> = results.iter().flatten().copied().collect();
                let f1: Vec<f64> = ok.iter().map(|r| r.0).collect();
                let gfr: Vec<f64> = ok.iter().map(|r| r.1).collect();
                println!(
                    "| {geometry:?} | {motion:?} | {} | {:.4} | {:.4} | {:.3} | {:.3} | {:.3} | {} |",
                    rules.name(),
                    f1.iter().sum::<f64>() / f1.len().max(1) as f64,
                    quantile(&f1, 0.01),
                    quantile(&gfr, 0.5),
                    quantile(&gfr, 0.9),
                    quantile(&gfr, 0.99),
                    results.len() - ok.len()
                );
            }
        }
    }
}
