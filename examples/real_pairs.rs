//! The real-pairs protocol (see `mvg_suite::real_pairs`): robust `F` on every pair of views
//! sharing at least 30 tracks in the Oxford sets, 30 % of the view-`j` points replaced by
//! uniform pixels, scored by the RMS Sampson distance of the ground-truth correspondences.
//!
//! ```sh
//! cargo run --release --example real_pairs -- [--seeds 5] [--first-seed 0] [--sigma 0.5]
//!     [--worst 10]
//! ```
//!
//! Rows: `estimate_fundamental`'s robust method (the shared robust path) under each rule set
//! of the parallax gate, and at two other noise levels. `benches/peers_real_pairs.py` runs
//! PoseLib and OpenCV's USAC_MAGSAC on the same cases (same seeds). Columns: median, 90 % and
//! 99 % quantiles and maximum of the RMS distance (px), cases above 1 px, failures.

use mvg::estimate::estimate_fundamental;
use mvg::estimate::fundamental::{fundamental_optimal, OptimalOptions};
use mvg::estimate::robust::GateRules;
use mvg::geom::{Mat3, Vec2};
use mvg_suite::real_pairs::{real_pairs, RealPair};
use mvg_suite::tables::{numeric_flag, quantile, robust_fundamental};

/// One row of the table: how to estimate `F` from a case.
type Method = Box<dyn Fn(&[Vec2], &[Vec2], u64) -> Option<Mat3>>;

/// `estimate_fundamental` (robust) at noise `sigma` with the gate's `rules`.
fn robust(rules: GateRules, sigma: f64) -> Method {
    Box::new(move |xi, xj, seed| {
        estimate_fundamental(xi, xj, sigma, &robust_fundamental(seed, rules))
            .ok()
            .map(|e| e.model)
    })
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seeds = numeric_flag(&args, "--seeds", 5.0) as u64;
    let first = numeric_flag(&args, "--first-seed", 0.0) as u64;
    let sigma = numeric_flag(&args, "--sigma", 0.5);
    let worst = numeric_flag(&args, "--worst", 10.0) as usize;
    let Some(pairs) = real_pairs() else {
        eprintln!("the Oxford sets are missing: nothing to run");
        return;
    };
    let methods: Vec<(&str, Method)> = vec![
        (
            "estimate_fundamental (robust, default gate)",
            robust(GateRules::default(), sigma),
        ),
        ("cheirality gate", robust(GateRules::Cheirality, sigma)),
        ("no gate", robust(GateRules::Off, sigma)),
        ("σ = 1", robust(GateRules::default(), 1.0)),
        ("σ = 0.8", robust(GateRules::default(), 0.8)),
    ];
    println!(
        "{} pairs, seeds {first}..{}, σ = {sigma} px: {} cases",
        pairs.len(),
        first + seeds,
        pairs.len() as u64 * seeds
    );
    let cases: Vec<(&RealPair, u64, Vec<Vec2>)> = pairs
        .iter()
        .flat_map(|p| (first..first + seeds).map(move |s| (p, s, p.contaminated(s))))
        .collect();
    println!("| method | median px | 90 % px | 99 % px | max px | > 1 px | fail |");
    println!("|---|---:|---:|---:|---:|---:|---:|");
    let optimum: Vec<f64> = cases
        .iter()
        .map(|(p, _, xj)| {
            let (a, b): (Vec<Vec2>, Vec<Vec2>) = (0..xj.len())
                .filter(|&k| xj[k] == p.xj[k])
                .map(|k| (p.xi[k], p.xj[k]))
                .unzip();
            fundamental_optimal(&a, &b, sigma, &OptimalOptions::default())
                .map_or(f64::NAN, |f| p.rms_sampson(&f.f))
        })
        .collect();
    let ok: Vec<f64> = optimum.iter().copied().filter(|v| v.is_finite()).collect();
    println!(
        "| optimal on the true inliers | {:.3} | {:.3} | {:.3} | {:.3} | {} | {} |",
        quantile(&ok, 0.5),
        quantile(&ok, 0.9),
        quantile(&ok, 0.99),
        ok.iter().copied().fold(0.0, f64::max),
        ok.iter().filter(|v| **v > 1.0).count(),
        optimum.len() - ok.len()
    );
    let mut first_rms = Vec::new();
    for (name, method) in &methods {
        let rms: Vec<f64> = cases
            .iter()
            .map(|(p, s, xj)| method(&p.xi, xj, *s).map_or(f64::NAN, |f| p.rms_sampson(&f)))
            .collect();
        let ok: Vec<f64> = rms.iter().copied().filter(|v| v.is_finite()).collect();
        println!(
            "| {name} | {:.3} | {:.3} | {:.3} | {:.3} | {} | {} |",
            quantile(&ok, 0.5),
            quantile(&ok, 0.9),
            quantile(&ok, 0.99),
            ok.iter().copied().fold(0.0, f64::max),
            ok.iter().filter(|v| **v > 1.0).count(),
            rms.len() - ok.len()
        );
        if first_rms.is_empty() {
            first_rms = rms;
        }
    }
    let mut order: Vec<usize> = (0..cases.len()).collect();
    order.sort_by(|&a, &b| first_rms[b].total_cmp(&first_rms[a]));
    println!("\nworst cases of the first row:");
    for &k in order.iter().take(worst) {
        let (p, s, _) = &cases[k];
        println!("  {} seed {s}: {:.3} px", p.name(), first_rms[k]);
    }
}
