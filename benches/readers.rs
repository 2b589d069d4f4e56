//! Track readers on the real data sets (skipped with a message when they are absent).

use criterion::{criterion_group, criterion_main, Criterion};
use mvg::io::{read_tracks, write_tracks_csv, TrackFormat};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let sets = [
        (
            "viff_dinosaur_points",
            "dinosaur/points.txt",
            TrackFormat::Viff,
        ),
        (
            "matrix_dinosaur_trimmed",
            "dinosaur_trimmed/rotdino.M_inliers.txt",
            TrackFormat::Matrix,
        ),
        ("vgg_house", "house", TrackFormat::Vgg),
        (
            "auto_dinosaur_points",
            "dinosaur/points.txt",
            TrackFormat::Auto,
        ),
    ];
    for (name, set, format) in sets {
        let Some(path) = mvg_suite::dataset(set) else {
            continue;
        };
        c.bench_function(name, |b| {
            b.iter(|| read_tracks(black_box(&path), format).unwrap())
        });
    }
    if let Some(path) = mvg_suite::dataset("dinosaur/points.txt") {
        let (tracks, _) = read_tracks(&path, TrackFormat::Viff).unwrap();
        let dir = std::env::temp_dir().join(format!("mvg-bench-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let csv = dir.join("dino.csv");
        write_tracks_csv(&csv, &tracks).unwrap();
        c.bench_function("csv_dinosaur_read", |b| {
            b.iter(|| read_tracks(black_box(&csv), TrackFormat::Csv).unwrap())
        });
        c.bench_function("csv_dinosaur_write", |b| {
            b.iter(|| write_tracks_csv(black_box(&csv), black_box(&tracks)).unwrap())
        });
        let _ = std::fs::remove_dir_all(&dir);
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
