//! Rank-4 factorization of a `3m × n` measurement matrix: exact thin SVD against the
//! randomized subspace iteration (default 2 power iterations, 4 oversampling columns), for
//! `m ∈ {10, 40, 100}` views and `n ∈ {100, 1000, 10000}` points. The SVD is left out where
//! `3m · n · min(3m, n)` exceeds that of 300×1000 (about 0.3 s): 120×10000 and 300×10000.
//! Run with `--noplot` (criterion's plotting of few samples is much slower than the bench).
//!
//! Input: an exact random rank-4 matrix plus `10⁻³` Gaussian noise (seeded).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use mvg::factorize::{rank4_factorize, Rank4Method};
use nalgebra::DMatrix;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use std::time::Duration;

fn measurement(rows: usize, cols: usize) -> DMatrix<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let p = DMatrix::from_fn(rows, 4, |_, _| rng.random_range(-1.0..1.0));
    let x = DMatrix::from_fn(4, cols, |_, _| rng.random_range(-1.0..1.0));
    let noise = DMatrix::from_fn(rows, cols, |_, _| 1e-3 * rng.random_range(-1.0..1.0));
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
                    b.iter(|| rank4_factorize(black_box(w), Rank4Method::Svd).unwrap())
                });
            }
            g.bench_with_input(BenchmarkId::new("subspace", &id), &w, |b, w| {
                b.iter(|| rank4_factorize(black_box(w), Rank4Method::subspace_default()).unwrap())
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
