//! Protocol B (docs/protocols.md): affine factorization, the Sturm–Triggs iteration from affine
//! depths, the one-shot factorization from the 8-point F chain and its iteration, as a
//! Markdown table (20 seeds per row).
//!
//! ```sh
//! cargo run --release --example iteration_tables
//! ```

use faer::Mat;
use mvg::factorize::{affine_depths, affine_factorize, iterate_factorization, IterateOptions};
use mvg::geom::{Vec2, Vec4};
use mvg::metrics::{compare_points, Alignment};
use mvg::standardize::{standardize_views, Standardization, StandardizedViews};
use mvg::synth::{sturm_triggs, Motion, Noise, Scene, SynthOptions};
use mvg::Tracks;
use std::collections::BTreeMap;
use std::time::Instant;

fn scene(motion: Motion, sigma: f64, seed: u64) -> Scene {
    let noise = if sigma > 0.0 {
        Noise::Gaussian { sigma }
    } else {
        Noise::None
    };
    sturm_triggs(motion, &SynthOptions::seeded(seed).with_noise(noise)).unwrap()
}

fn pixels(t: &Tracks) -> Vec<Vec<Vec2>> {
    (0..t.views())
        .map(|i| (0..t.tracks()).map(|p| t.get(i, p).unwrap()).collect())
        .collect()
}

fn standardized(s: &Scene) -> StandardizedViews {
    standardize_views(&pixels(&s.tracks), Standardization::Hartley).unwrap()
}

/// Depths chained through the serial chain of 8-point F's.
fn chain_start(s: &Scene, v: &StandardizedViews) -> Mat<f64> {
    mvg::testing::serial_chain_depths(&s.tracks, v)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let k = v.len();
    if k % 2 == 1 {
        v[k / 2]
    } else {
        0.5 * (v[k / 2 - 1] + v[k / 2])
    }
}

/// One method's result on one scene.
#[derive(Clone, Default)]
struct Run {
    mean_px: f64,
    rms_px: f64,
    err_3d: f64,
    iterations: f64,
    ms: f64,
    stop: String,
}

fn main() {
    const SEEDS: u64 = 20;
    let names = [
        "affine factorization",
        "iterated from λ = 1",
        "one-shot from F chain",
        "iterated from F chain",
        "(8-point F chain alone)",
    ];
    println!("| motion | σ px | method | mean 2D px | RMS 2D px | 3D % | iterations median [min–max] | stops | ms/call median |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for motion in [Motion::Lateral, Motion::Circular] {
        for sigma in [0.5, 1.0, 2.0] {
            let mut rows: Vec<Vec<Run>> = vec![Vec::new(); names.len()];
            for seed in 1..=SEEDS {
                let s = scene(motion, sigma, seed);
                let truth: Vec<Option<nalgebra::Vector3<f64>>> =
                    s.points.iter().map(|p| Some(*p)).collect();
                let err3d = |pts: &[Vec4]| {
                    let o: Vec<Option<Vec4>> = pts.iter().map(|p| Some(*p)).collect();
                    compare_points(&o, &truth, Alignment::Projective)
                        .map_or(f64::NAN, |c| c.error_3d_percent)
                };
                let t0 = Instant::now();
                let a = affine_factorize(&pixels(&s.tracks), Standardization::Hartley).unwrap();
                rows[0].push(Run {
                    mean_px: a.reprojection.mean,
                    rms_px: a.reprojection.rms,
                    err_3d: err3d(&a.points),
                    ms: t0.elapsed().as_secs_f64() * 1e3,
                    ..Default::default()
                });
                let v = standardized(&s);
                let opts = IterateOptions::default();
                let go = |d: &Mat<f64>, o: &IterateOptions| {
                    let t0 = Instant::now();
                    let r = iterate_factorization(&v.x, d, Some(&v.transforms), o).unwrap();
                    Run {
                        mean_px: r.reprojection.mean,
                        rms_px: r.reprojection.rms,
                        err_3d: err3d(&r.x),
                        iterations: r.iterations as f64,
                        ms: t0.elapsed().as_secs_f64() * 1e3,
                        stop: format!("{:?}", r.stop),
                    }
                };
                rows[1].push(go(&affine_depths(10, 50), &opts));
                let t0 = Instant::now();
                let chain = chain_start(&s, &v);
                let chain_ms = t0.elapsed().as_secs_f64() * 1e3;
                rows[2].push(go(&chain, &opts.one_shot()));
                rows[3].push(go(&chain, &opts));
                rows[4].push(Run {
                    mean_px: f64::NAN,
                    rms_px: f64::NAN,
                    err_3d: f64::NAN,
                    ms: chain_ms,
                    ..Default::default()
                });
            }
            for (name, r) in names.iter().zip(&rows) {
                let n = r.len() as f64;
                let mean = |f: fn(&Run) -> f64| r.iter().map(f).sum::<f64>() / n;
                let mut its: Vec<f64> = r.iter().map(|x| x.iterations).collect();
                let (lo, hi) = its
                    .iter()
                    .fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
                let iters = if hi > 0.0 {
                    format!("{} [{lo}–{hi}]", median(&mut its))
                } else {
                    "—".to_string()
                };
                let mut stops: BTreeMap<&str, usize> = BTreeMap::new();
                for x in r.iter().filter(|x| !x.stop.is_empty()) {
                    *stops.entry(x.stop.as_str()).or_default() += 1;
                }
                let stops: Vec<String> = stops.iter().map(|(k, v)| format!("{k} {v}")).collect();
                let mut ms: Vec<f64> = r.iter().map(|x| x.ms).collect();
                println!(
                    "| {motion:?} | {sigma} | {name} | {:.3} | {:.3} | {:.3} | {iters} | {} | {:.3} |",
                    mean(|x| x.mean_px),
                    mean(|x| x.rms_px),
                    mean(|x| x.err_3d),
                    stops.join(", "),
                    median(&mut ms)
                );
            }
        }
    }
}
