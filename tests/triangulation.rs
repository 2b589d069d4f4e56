//! Linear triangulation and DLT resection: ground-truth recovery, noise behaviour,
//! independence from the pixel scale, and degenerate inputs.

use mvg::camera::{decompose, intrinsics, MetricCamera};
use mvg::geom::{dehom3, projective_distance, Mat3, Mat34, Vec2, Vec4};
use mvg::resect::resect_dlt;
use mvg::triangulate::{triangulate_point, triangulate_tracks, TriangulateOptions};
use mvg::Tracks;
use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Cameras on an arc looking at the origin, points in a unit ball, pixel noise `sigma`.
fn scene(
    views: usize,
    points: usize,
    sigma: f64,
    seed: u64,
) -> (Vec<Mat34>, Vec<Vector3<f64>>, Tracks) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let k = intrinsics(800.0, 800.0, 320.0, 240.0, 0.0);
    let cams: Vec<Mat34> = (0..views)
        .map(|i| {
            let a = -0.6 + 1.2 * i as f64 / (views.max(2) - 1) as f64;
            let c = Vector3::new(6.0 * a.sin(), 0.3 * (i as f64).sin(), -6.0 * a.cos());
            MetricCamera::look_at(k, c, Vector3::zeros(), Vector3::new(0.0, -1.0, 0.0))
                .unwrap()
                .projection()
        })
        .collect();
    let pts: Vec<Vector3<f64>> = (0..points)
        .map(|_| {
            Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            )
        })
        .collect();
    let mut tracks = Tracks::new(views, points);
    for (i, p) in cams.iter().enumerate() {
        for (j, x) in pts.iter().enumerate() {
            let y = p * Vec4::new(x.x, x.y, x.z, 1.0);
            let nx: f64 = rng.random::<f64>() - 0.5;
            let ny: f64 = rng.random::<f64>() - 0.5;
            tracks.set(
                i,
                j,
                Vec2::new(
                    y.x / y.z + sigma * nx * 12f64.sqrt(),
                    y.y / y.z + sigma * ny * 12f64.sqrt(),
                ),
            );
        }
    }
    (cams, pts, tracks)
}

#[test]
fn triangulation_recovers_exact_points_and_depths() {
    let (cams, pts, tracks) = scene(5, 30, 0.0, 1);
    let out = triangulate_tracks(&cams, &tracks, &TriangulateOptions::default()).unwrap();
    for (j, t) in out.iter().enumerate() {
        let t = t.as_ref().unwrap();
        let x = dehom3(&t.x).unwrap();
        assert!((x - pts[j]).norm() < 1e-9, "track {j}: {x} vs {}", pts[j]);
        for &(i, lam) in &t.depths {
            let y = cams[i] * t.x;
            let p = tracks.get(i, j).unwrap();
            assert!((y - lam * nalgebra::Vector3::new(p.x, p.y, 1.0)).norm() < 1e-9 * y.norm());
            assert!(lam > 0.0);
        }
    }
}

#[test]
fn triangulation_error_grows_linearly_with_noise() {
    let rms = |sigma: f64| {
        let (cams, pts, tracks) = scene(6, 200, sigma, 7);
        let out = triangulate_tracks(&cams, &tracks, &TriangulateOptions::default()).unwrap();
        let e: f64 = out
            .iter()
            .zip(&pts)
            .map(|(t, p)| (dehom3(&t.as_ref().unwrap().x).unwrap() - p).norm_squared())
            .sum();
        (e / pts.len() as f64).sqrt()
    };
    let (a, b) = (rms(0.5), rms(1.0));
    assert!(a > 0.0 && a < 0.01, "3D RMS at 0.5 px: {a}");
    assert!((b / a - 2.0).abs() < 0.3, "ratio {}", b / a);
}

#[test]
fn triangulation_does_not_depend_on_pixel_scale() {
    let (cams, _, tracks) = scene(4, 20, 1.0, 3);
    let base = triangulate_tracks(&cams, &tracks, &TriangulateOptions::default()).unwrap();
    for s in [1e-3, 1e-1, 10.0, 1e3] {
        // Scale about the origin and shift: x' = s x + (5000 s, −300 s).
        let (dx, dy) = (5000.0 * s, -300.0 * s);
        let t = Mat3::new(s, 0.0, dx, 0.0, s, dy, 0.0, 0.0, 1.0);
        let scaled_cams: Vec<Mat34> = cams.iter().map(|p| t * p).collect();
        let scaled = tracks.map_points(|_, p| p * s + Vec2::new(dx, dy));
        let out =
            triangulate_tracks(&scaled_cams, &scaled, &TriangulateOptions::default()).unwrap();
        for (a, b) in base.iter().zip(&out) {
            let (a, b) = (a.as_ref().unwrap(), b.as_ref().unwrap());
            assert!(
                projective_distance(a.x.as_slice(), b.x.as_slice()) < 1e-9,
                "scale {s}"
            );
        }
    }
}

#[test]
fn triangulation_refuses_degenerate_rays() {
    // Two views with the same centre: the rays coincide.
    let k = intrinsics(500.0, 500.0, 0.0, 0.0, 0.0);
    let a = MetricCamera::look_at(
        k,
        Vector3::new(0.0, 0.0, -5.0),
        Vector3::zeros(),
        Vector3::new(0.0, -1.0, 0.0),
    )
    .unwrap()
    .projection();
    let b = MetricCamera::look_at(
        k,
        Vector3::new(0.0, 0.0, -5.0),
        Vector3::new(0.3, 0.0, 0.0),
        Vector3::new(0.0, -1.0, 0.0),
    )
    .unwrap()
    .projection();
    let x = Vec4::new(0.1, 0.2, 0.3, 1.0);
    let err = triangulate_point(&[a, b], &[a * x, b * x]).unwrap_err();
    assert!(err.is_degenerate(), "{err}");
    assert!(!triangulate_point(&[a], &[a * x])
        .unwrap_err()
        .is_degenerate());
}

#[test]
fn resection_recovers_the_camera() {
    let (cams, pts, tracks) = scene(3, 12, 0.0, 5);
    for (i, p) in cams.iter().enumerate() {
        let image: Vec<Vec2> = (0..pts.len()).map(|j| tracks.get(i, j).unwrap()).collect();
        let r = resect_dlt(&pts, &image).unwrap();
        assert!(projective_distance(r.p.as_slice(), p.as_slice()) < 1e-9);
        assert!(r.depths.iter().all(|&d| d > 0.0));
        let (m, _) = decompose(&r.p).unwrap();
        assert!((m.k[(0, 0)] - 800.0).abs() < 1e-6 && (m.k[(1, 2)] - 240.0).abs() < 1e-6);
    }
}

#[test]
fn resection_does_not_depend_on_pixel_scale_and_degrades_gracefully() {
    let (_, pts, tracks) = scene(2, 40, 0.5, 9);
    let image: Vec<Vec2> = (0..pts.len()).map(|j| tracks.get(0, j).unwrap()).collect();
    let base = resect_dlt(&pts, &image).unwrap();
    for s in [1e-3, 1e3] {
        let scaled: Vec<Vec2> = image.iter().map(|p| p * s).collect();
        let r = resect_dlt(&pts, &scaled).unwrap();
        let t = Mat3::new(1.0 / s, 0.0, 0.0, 0.0, 1.0 / s, 0.0, 0.0, 0.0, 1.0);
        assert!(
            projective_distance((t * r.p).as_slice(), base.p.as_slice()) < 1e-9,
            "scale {s}"
        );
    }
    // Noisy points: reprojection error of the order of the noise.
    let e: f64 = pts
        .iter()
        .zip(&image)
        .map(|(x, u)| {
            let y = base.p * Vec4::new(x.x, x.y, x.z, 1.0);
            (Vec2::new(y.x / y.z, y.y / y.z) - u).norm_squared()
        })
        .sum();
    let rms = (e / (2.0 * pts.len() as f64)).sqrt();
    assert!(rms < 0.6, "rms {rms}");
}

#[test]
fn resection_refuses_coplanar_points_and_too_few() {
    let (_, pts, tracks) = scene(1, 10, 0.0, 2);
    let flat: Vec<Vector3<f64>> = pts.iter().map(|p| Vector3::new(p.x, p.y, 0.5)).collect();
    let image: Vec<Vec2> = (0..10).map(|j| tracks.get(0, j).unwrap()).collect();
    let err = resect_dlt(&flat, &image).unwrap_err();
    assert!(
        err.is_degenerate() && err.to_string().contains("coplanar"),
        "{err}"
    );
    let err = resect_dlt(&pts[..5], &image[..5]).unwrap_err();
    assert!(
        !err.is_degenerate() && err.to_string().contains("at least 6"),
        "{err}"
    );
}

#[test]
fn sparse_views_and_short_tracks_are_handled() {
    let (cams, pts, mut tracks) = scene(4, 10, 0.0, 8);
    // View 3 keeps a single observation; track 0 is then seen in views 0 and 3 only.
    for j in 1..10 {
        tracks.clear(3, j);
    }
    tracks.clear(1, 0);
    tracks.clear(2, 0);
    // Track 1 is seen in one view: not triangulated.
    tracks.clear(1, 1);
    tracks.clear(2, 1);
    let out = triangulate_tracks(&cams, &tracks, &TriangulateOptions::default()).unwrap();
    assert!(out[1].is_none());
    for j in [0, 2, 5, 9] {
        let x = dehom3(&out[j].as_ref().unwrap().x).unwrap();
        assert!((x - pts[j]).norm() < 1e-8, "track {j}");
    }
    // The view with a single observation borrows the global transform: still scale-free.
    let s = 1e3;
    let t = Mat3::new(s, 0.0, 7.0, 0.0, s, 3.0, 0.0, 0.0, 1.0);
    let scaled_cams: Vec<Mat34> = cams.iter().map(|p| t * p).collect();
    let scaled = tracks.map_points(|_, p| p * s + Vec2::new(7.0, 3.0));
    let again = triangulate_tracks(&scaled_cams, &scaled, &TriangulateOptions::default()).unwrap();
    for (a, b) in out.iter().zip(&again) {
        if let (Some(a), Some(b)) = (a, b) {
            assert!(projective_distance(a.x.as_slice(), b.x.as_slice()) < 1e-9);
        }
    }
    let strict = TriangulateOptions {
        min_views: 3,
        ..TriangulateOptions::default()
    };
    let out = triangulate_tracks(&cams, &tracks, &strict).unwrap();
    assert!(out[0].is_none() && out[2].is_some());
}
