//! Rank-4 factorization of a `3m × n` measurement matrix: exact thin SVD against the
//! randomized subspace iteration (default 2 power iterations, 4 oversampling columns), for
//! `m ∈ {10, 40, 100}` views and `n ∈ {100, 1000, 10000}` points. The SVD is left out where
//! `3m · n · min(3m, n)` exceeds that of 300×1000 (about 0.3 s): 120×10000 and 300×10000.
//! Run with `--noplot` (criterion's plotting of few samples is much slower than the bench).
//!
//! Input: an exact random rank-4 matrix plus `10⁻³` Gaussian noise (seeded).
//!
//! Then the whole projective factorization (`factorize`, automatic rank-4 method) and its
//! stages — the pairwise 8-point F's with the depth chain (`recover_depths`), and the balancing
//! of W (`balance_measurement`) — on protocol C scenes (arc of cameras round the unit cube, ±1
//! px) of m ∈ {10, 40, 100, 300} views × n ∈ {100, 1 000, 10 000, 100 000} points, skipping the
//! sizes whose W exceeds 3·10⁷ entries (m·n > 10⁷: 300 × 100 000 and 100 × 100 000), which
//! would need gigabytes and minutes per sample.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use faer::Mat;
use mvg::factorize::{
    balance_measurement, factorize, measurement_matrix, rank4_factorize, recover_depths,
    BalanceOptions, DepthOptions, FactorizeOptions, PairEstimation, PairEstimator, Rank4Method,
};
use mvg::standardize::{hartley_of, homogeneous_in_frames};
use mvg::synth::{arc, ArcParams, Noise, SynthOptions};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use std::time::Duration;

fn measurement(rows: usize, cols: usize) -> Mat<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let p = Mat::from_fn(rows, 4, |_, _| rng.random_range(-1.0..1.0));
    let x = Mat::from_fn(4, cols, |_, _| rng.random_range(-1.0..1.0));
    let noise = Mat::from_fn(rows, cols, |_, _| 1e-3 * rng.random_range(-1.0..1.0));
    p * x + noise
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("rank4");
    g.sample_size(10).measurement_time(Duration::from_secs(2));
    for m in [10usize, 40, 100] {
        for n in [100usize, 1000, 10000] {
            let w = measurement(3 * m, n);
            let id = format!("m{m}_n{n}");
            // The SVD is O(m n min(3m, n)); beyond the 300×1000 cost it is skipped.
            if 3 * m * n * (3 * m).min(n) <= 300 * 1000 * 300 {
                g.bench_with_input(BenchmarkId::new("svd", &id), &w, |b, w| {
                    b.iter(|| rank4_factorize(black_box(w).as_ref(), Rank4Method::Svd).unwrap())
                });
            }
            g.bench_with_input(BenchmarkId::new("subspace", &id), &w, |b, w| {
                b.iter(|| {
                    rank4_factorize(black_box(w).as_ref(), Rank4Method::subspace_default()).unwrap()
                })
            });
        }
    }
    g.finish();
}

fn scene(m: usize, n: usize) -> Vec<Vec<mvg::geom::Vec2>> {
    let s = arc(
        &ArcParams {
            lines: 0,
            ..ArcParams::default()
        },
        &SynthOptions::seeded(1)
            .with_views(m)
            .with_points(n)
            .with_noise(Noise::Uniform { half_width: 1.0 }),
    )
    .expect("scene");
    (0..m)
        .map(|i| (0..n).map(|p| s.tracks.get(i, p).unwrap()).collect())
        .collect()
}

fn bench_pipeline(c: &mut Criterion) {
    let mut g = c.benchmark_group("factorize");
    g.sample_size(10).measurement_time(Duration::from_secs(2));
    for m in [10usize, 40, 100, 300] {
        for n in [100usize, 1000, 10000, 100000] {
            if m * n > 10_000_000 {
                continue;
            }
            let x = scene(m, n);
            let id = format!("m{m}_n{n}");
            let opts = FactorizeOptions::default();
            g.bench_with_input(BenchmarkId::new("end_to_end", &id), &x, |b, x| {
                b.iter(|| factorize(black_box(x), &opts).unwrap())
            });
            let transforms: Vec<_> = x.iter().map(|v| hartley_of(v).unwrap()).collect();
            let est = PairEstimation::new(PairEstimator::EightPoint, 1.0, 0);
            g.bench_with_input(BenchmarkId::new("pairs_and_depths", &id), &x, |b, x| {
                b.iter(|| {
                    recover_depths(black_box(x), &transforms, &DepthOptions::default(), &est)
                        .unwrap()
                })
            });
            let rec = recover_depths(&x, &transforms, &DepthOptions::default(), &est).unwrap();
            let xs = homogeneous_in_frames(&x, &transforms);
            let w = measurement_matrix(&xs, &rec.chain.depths);
            g.bench_with_input(BenchmarkId::new("balance", &id), &w, |b, w| {
                b.iter(|| {
                    let mut w = w.clone();
                    balance_measurement(w.as_mut(), 1, &BalanceOptions::default()).unwrap()
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench, bench_pipeline);
criterion_main!(benches);
