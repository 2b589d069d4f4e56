//! Matching tensors from cameras: one 4×4 minor per entry.

use criterion::{criterion_group, criterion_main, Criterion};
use mvg::geom::Mat34;
use mvg::tensor::{
    epipole, fundamental_from_cameras, quadrifocal_from_cameras, trifocal_from_cameras, JointImage,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

fn cameras(n: usize) -> Vec<Mat34> {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    (0..n)
        .map(|_| Mat34::from_fn(|_, _| rng.random_range(-1.0..1.0)))
        .collect()
}

fn bench(c: &mut Criterion) {
    let p = cameras(4);
    c.bench_function("fundamental_from_cameras", |b| {
        b.iter(|| fundamental_from_cameras(black_box(&p[0]), black_box(&p[1])))
    });
    c.bench_function("epipole", |b| {
        b.iter(|| epipole(black_box(&p[0]), black_box(&p[1])))
    });
    c.bench_function("trifocal_from_cameras", |b| {
        b.iter(|| trifocal_from_cameras(black_box(&p[0]), black_box(&p[1]), black_box(&p[2])))
    });
    c.bench_function("quadrifocal_from_cameras", |b| {
        b.iter(|| {
            quadrifocal_from_cameras(
                black_box(&p[0]),
                black_box(&p[1]),
                black_box(&p[2]),
                black_box(&p[3]),
            )
        })
    });
    let many = cameras(36);
    c.bench_function("joint_image_all_consecutive_F_36_views", |b| {
        b.iter(|| {
            let j = JointImage::new(black_box(&many));
            (0..35)
                .map(|i| j.fundamental(i, i + 1)[(0, 0)])
                .sum::<f64>()
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
