//! Linear triangulation (reduced 2m×4 system) and DLT resection.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use mvg::geom::{Vec2, Vec3};
use mvg::resect::resect_dlt;
use mvg::synth::{generate, Noise, Protocol, SynthOptions};
use mvg::triangulate::{triangulate_point, triangulate_tracks, TriangulateOptions};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("triangulate_point");
    for views in [2usize, 10, 36] {
        let s = generate(
            Protocol::Circular,
            &SynthOptions::seeded(1)
                .with_views(views)
                .with_points(6)
                .with_noise(Noise::Gaussian { sigma: 0.5 }),
        )
        .unwrap();
        let cams = s.projective_cameras();
        let xs: Vec<Vec3> = (0..views)
            .map(|i| {
                let p = s.tracks.get(i, 0).unwrap();
                Vec3::new(p.x, p.y, 1.0)
            })
            .collect();
        g.bench_with_input(BenchmarkId::from_parameter(views), &views, |b, _| {
            b.iter(|| triangulate_point(black_box(&cams), black_box(&xs)).unwrap())
        });
    }
    g.finish();

    let s = generate(
        Protocol::Circular,
        &SynthOptions::seeded(2)
            .with_views(10)
            .with_points(1000)
            .with_noise(Noise::Gaussian { sigma: 0.5 }),
    )
    .unwrap();
    let cams = s.projective_cameras();
    c.bench_function("triangulate_tracks_10_views_1000_points", |b| {
        b.iter(|| {
            triangulate_tracks(
                black_box(&cams),
                black_box(&s.tracks),
                &TriangulateOptions::default(),
            )
            .unwrap()
        })
    });
    if let (Some(points), Some(dino_cams)) = (
        mvg_suite::dataset("dinosaur/points.txt"),
        mvg_suite::dataset("dinosaur/dino_Ps.txt"),
    ) {
        let tracks = mvg::io::read_viff(&points).unwrap();
        let cams = mvg::io::read_dino_cameras(&dino_cams).unwrap();
        c.bench_function("triangulate_tracks_dinosaur_36x4983", |b| {
            b.iter(|| {
                triangulate_tracks(
                    black_box(&cams),
                    black_box(&tracks),
                    &TriangulateOptions::default(),
                )
                .unwrap()
            })
        });
    }

    let mut g = c.benchmark_group("resect_dlt");
    for n in [6usize, 100, 1000] {
        let s = generate(
            Protocol::Circular,
            &SynthOptions::seeded(3)
                .with_views(2)
                .with_points(n)
                .with_noise(Noise::Gaussian { sigma: 0.5 }),
        )
        .unwrap();
        let image: Vec<Vec2> = (0..n).map(|j| s.tracks.get(0, j).unwrap()).collect();
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| resect_dlt(black_box(&s.points), black_box(&image)).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
