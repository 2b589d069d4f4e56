//! Projective bundle adjustment on protocol B scenes (circular motion, Gaussian σ = 1 px) with
//! 60 % of the entries missing at random, started from the true cameras and the true points
//! moved by up to ±1 world unit per coordinate (the scene's radius is 100).
//!
//! - `solve`: one whole adjustment (`bundle_adjust_projective`, default options) of 20 views ×
//!   1000 points.
//! - `iteration`: one linearization and one damped step of the sparse method (the work of an
//!   iteration whose first step is accepted) for m × n of 20 × 1000, 50 × 4000 and
//!   100 × 10000, i.e. about 8 000, 80 000 and 400 000 observations, with the dense and the
//!   sparse factorization of the reduced camera system.
//!
//! Run with `--noplot` (criterion's plotting of few samples is much slower than the bench).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use mvg::bundle::{bundle_adjust_projective, BundleOptions, ProjectiveBundle};
use mvg::geom::{Mat34, Vec4};
use mvg::optimize::{LocalModel, NumericalMethod, ReducedSolver, SchurMethod, SolverOptions};
use mvg::synth::{generate, Missing, Noise, Protocol, SynthOptions};
use mvg::Tracks;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use std::time::Duration;

fn scene(m: usize, n: usize) -> (Vec<Mat34>, Vec<Vec4>, Tracks) {
    let opts = SynthOptions::seeded(1)
        .with_views(m)
        .with_points(n)
        .with_noise(Noise::Gaussian { sigma: 1.0 })
        .with_missing(Missing::Random { fraction: 0.6 });
    let s = generate(Protocol::Circular, &opts).expect("scene");
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let points = s
        .points
        .iter()
        .map(|x| {
            let y = x.map(|v| v + rng.random_range(-1.0..1.0));
            Vec4::new(y.x, y.y, y.z, 1.0)
        })
        .collect();
    (s.projective_cameras(), points, s.tracks)
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("bundle");
    g.sample_size(10).measurement_time(Duration::from_secs(3));
    let (cams, pts, tracks) = scene(20, 1000);
    g.bench_function("solve/m20_n1000", |b| {
        b.iter(|| {
            bundle_adjust_projective(&cams, &pts, black_box(&tracks), &BundleOptions::default())
                .unwrap()
        })
    });
    for (m, n) in [(20usize, 1000usize), (50, 4000), (100, 10000)] {
        let (cams, pts, tracks) = scene(m, n);
        let (problem, state) = ProjectiveBundle::new(&cams, &pts, &tracks, 1.0).unwrap();
        let id = format!("m{m}_n{n}_v{}", tracks.observations());
        for (name, solver) in [
            ("dense", ReducedSolver::Dense),
            ("sparse", ReducedSolver::Sparse),
        ] {
            let opts = SolverOptions::default();
            let method = SchurMethod::new(&problem, &opts, solver).unwrap();
            g.bench_with_input(BenchmarkId::new(name, &id), &state, |b, state| {
                b.iter(|| {
                    let local = method.linearize(black_box(state));
                    local.step(1e-4).unwrap()
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
