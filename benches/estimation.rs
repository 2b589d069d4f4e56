//! Estimation of matching tensors from correspondences: minimal solvers, linear and optimal
//! estimators, robust estimation with gross outliers.
//!
//! Inputs are protocol-J scenes ([`mvg::synth::protocol_j::trial`]: f = 1000 px, 1000 × 1000 px,
//! forward motion, σ = 1 px) with fixed seeds; outliers replace the view-j point of a seeded
//! random 30 % of the correspondences by a point uniform in the image.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, SamplingMode};
use mvg::estimate::essential::{calibrated_points, essential_5point, essential_8point};
use mvg::estimate::fundamental::{
    fundamental_7point, fundamental_8point, OptimalMethod, OptimalOptions,
};
use mvg::estimate::homography::{homography_4point_raw, homography_dlt};
use mvg::estimate::quadrifocal::quadrifocal_linear;
use mvg::estimate::trifocal::{trifocal_linear, TrifocalFeatures};
use mvg::estimate::{
    estimate_fundamental, estimate_homography, estimate_trifocal, FundamentalMethod,
    HomographyMethod, RobustEstimation, TrifocalMethod,
};
use mvg::geom::Vec2;
use mvg::synth::protocol_j::{trial, Geometry, Motion, Trial, IMAGE_PX};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use std::time::Duration;

fn scene(views: usize, geometry: Geometry, n: usize, seed: u64) -> Trial {
    trial(views, geometry, Motion::Forward, n, 1.0, seed).expect("protocol-J scene")
}

/// The view-j points with a seeded `fraction` of them replaced by points uniform in the image.
fn with_outliers(xj: &[Vec2], fraction: f64, seed: u64) -> Vec<Vec2> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = xj.to_vec();
    let m = (fraction * xj.len() as f64).round() as usize;
    let mut order: Vec<usize> = (0..xj.len()).collect();
    for k in 0..m {
        let r = rng.random_range(k..xj.len());
        order.swap(k, r);
        out[order[k]] = Vec2::new(
            IMAGE_PX * rng.random::<f64>(),
            IMAGE_PX * rng.random::<f64>(),
        );
    }
    out
}

fn optimal(method: OptimalMethod) -> FundamentalMethod {
    FundamentalMethod::Optimal(OptimalOptions {
        method,
        ..OptimalOptions::default()
    })
}

fn minimal_solvers(c: &mut Criterion) {
    let mut g = c.benchmark_group("minimal");
    let t = scene(2, Geometry::Strong, 7, 1);
    let (xi, xj) = (t.noisy[0].clone(), t.noisy[1].clone());
    g.bench_function("fundamental_7point", |b| {
        b.iter(|| fundamental_7point(black_box(&xi), black_box(&xj)))
    });
    let k = t.cameras[0].k;
    let ci = calibrated_points(&k, &xi[..5]).expect("intrinsics");
    let cj = calibrated_points(&k, &xj[..5]).expect("intrinsics");
    g.bench_function("essential_5point", |b| {
        b.iter(|| essential_5point(black_box(&ci), black_box(&cj)))
    });
    let p = scene(2, Geometry::Planar, 4, 2);
    g.bench_function("homography_4point", |b| {
        b.iter(|| homography_4point_raw(black_box(&p.noisy[0]), black_box(&p.noisy[1])))
    });
    g.finish();
}

fn linear_estimators(c: &mut Criterion) {
    let mut g = c.benchmark_group("linear");
    let t = scene(2, Geometry::Strong, 100, 3);
    let (xi, xj) = (&t.noisy[0], &t.noisy[1]);
    g.bench_function("fundamental_8point_100", |b| {
        b.iter(|| fundamental_8point(black_box(xi), black_box(xj)))
    });
    let k = t.cameras[0].k;
    let ci = calibrated_points(&k, xi).expect("intrinsics");
    let cj = calibrated_points(&k, xj).expect("intrinsics");
    g.bench_function("essential_8point_100", |b| {
        b.iter(|| essential_8point(black_box(&ci), black_box(&cj)))
    });
    let p = scene(2, Geometry::Planar, 100, 4);
    g.bench_function("homography_dlt_100", |b| {
        b.iter(|| homography_dlt(black_box(&p.noisy[0]), black_box(&p.noisy[1])))
    });
    g.finish();
    let mut g = c.benchmark_group("linear_multiview");
    g.sample_size(30).sampling_mode(SamplingMode::Flat);
    let t3 = scene(3, Geometry::Strong, 100, 5);
    let features = TrifocalFeatures {
        points: (0..100)
            .map(|k| [t3.noisy[0][k], t3.noisy[1][k], t3.noisy[2][k]])
            .collect(),
        ..Default::default()
    };
    g.bench_function("trifocal_linear_100", |b| {
        b.iter(|| trifocal_linear(black_box(&features)))
    });
    let t4 = scene(4, Geometry::Strong, 50, 6);
    let x4 = [
        t4.noisy[0].as_slice(),
        &t4.noisy[1],
        &t4.noisy[2],
        &t4.noisy[3],
    ];
    g.bench_function("quadrifocal_linear_50", |b| {
        b.iter(|| quadrifocal_linear(black_box(x4)))
    });
    g.finish();
}

fn optimal_estimators(c: &mut Criterion) {
    let mut g = c.benchmark_group("optimal");
    // Milliseconds per call: flat sampling keeps the run within the measurement time.
    g.sample_size(20).sampling_mode(SamplingMode::Flat);
    for n in [100usize, 1000] {
        let t = scene(2, Geometry::Strong, n, 7);
        let (xi, xj) = (&t.noisy[0], &t.noisy[1]);
        for (name, method) in [
            ("reduced", OptimalMethod::Reduced),
            ("direct", OptimalMethod::Direct),
        ] {
            let method = optimal(method);
            g.bench_with_input(
                BenchmarkId::new(format!("fundamental_{name}"), n),
                &n,
                |b, _| b.iter(|| estimate_fundamental(black_box(xi), black_box(xj), 1.0, &method)),
            );
        }
    }
    let t3 = scene(3, Geometry::Strong, 100, 8);
    let method = TrifocalMethod::Optimal(Default::default());
    g.bench_function("trifocal_optimal_100", |b| {
        b.iter(|| {
            estimate_trifocal(
                black_box(&t3.noisy[0]),
                black_box(&t3.noisy[1]),
                black_box(&t3.noisy[2]),
                1.0,
                &method,
            )
        })
    });
    g.finish();
}

fn robust_estimators(c: &mut Criterion) {
    let mut g = c.benchmark_group("robust");
    g.sample_size(20).sampling_mode(SamplingMode::Flat);
    let robust = FundamentalMethod::Robust(RobustEstimation::default());
    // The search alone, without the total-distribution refinement over all correspondences.
    let search_only = FundamentalMethod::Robust(RobustEstimation {
        refine: None,
        ..RobustEstimation::default()
    });
    for n in [100usize, 1000] {
        let t = scene(2, Geometry::Strong, n, 9);
        let xj = with_outliers(&t.noisy[1], 0.3, 10);
        g.bench_with_input(BenchmarkId::new("fundamental_30pct", n), &n, |b, _| {
            b.iter(|| estimate_fundamental(black_box(&t.noisy[0]), black_box(&xj), 1.0, &robust))
        });
        g.bench_with_input(
            BenchmarkId::new("fundamental_30pct_search_only", n),
            &n,
            |b, _| {
                b.iter(|| {
                    estimate_fundamental(black_box(&t.noisy[0]), black_box(&xj), 1.0, &search_only)
                })
            },
        );
    }
    let p = scene(2, Geometry::Planar, 100, 11);
    let pj = with_outliers(&p.noisy[1], 0.3, 12);
    let robust_h = HomographyMethod::Robust(RobustEstimation::default());
    g.bench_function("homography_30pct/100", |b| {
        b.iter(|| estimate_homography(black_box(&p.noisy[0]), black_box(&pj), 1.0, &robust_h))
    });
    g.finish();
}

fn config() -> Criterion {
    Criterion::default().warm_up_time(Duration::from_secs(1))
}

criterion_group! {
    name = benches;
    config = config();
    targets = minimal_solvers, linear_estimators, optimal_estimators, robust_estimators
}
criterion_main!(benches);
