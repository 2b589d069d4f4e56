//! Linear triangulation and DLT resection: ground-truth recovery, noise behaviour,
//! independence from the pixel scale, and degenerate inputs.

use mvg::camera::{decompose, intrinsics, MetricCamera};
use mvg::geom::{dehom3, projective_distance, Mat3, Mat34, Vec2, Vec4};
use mvg::metrics::{ml_residual_floor, projective_measurements, reprojection_stats_of};
use mvg::resect::resect_dlt;
use mvg::synth::{arc, ArcParams, Noise, Scene, SynthOptions};
use mvg::testing::assert_per_trial;
use mvg::triangulate::{triangulate_point, triangulate_tracks, TriangulateOptions};
use mvg::Tracks;
use nalgebra::Vector3;

/// Protocol D (cameras on a 90° arc around the unit cube, points only) with uniform noise of
/// standard deviation `sigma` px.
fn arc_scene(views: usize, points: usize, sigma: f64, seed: u64) -> Scene {
    let noise = if sigma > 0.0 {
        Noise::Uniform {
            half_width: sigma * 3f64.sqrt(),
        }
    } else {
        Noise::None
    };
    let opts = SynthOptions::seeded(seed)
        .with_views(views)
        .with_points(points)
        .with_noise(noise);
    let params = ArcParams {
        lines: 0,
        ..ArcParams::default()
    };
    arc(&params, &opts).unwrap()
}

/// [`arc_scene`]'s true cameras, true points and measured tracks.
fn scene(
    views: usize,
    points: usize,
    sigma: f64,
    seed: u64,
) -> (Vec<Mat34>, Vec<Vector3<f64>>, Tracks) {
    let s = arc_scene(views, points, sigma, seed);
    let cams = s.cameras.iter().map(|c| c.projection()).collect();
    (cams, s.points, s.tracks)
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

/// Protocol D (6 views, 200 points), 50 seeds: the triangulated points reproject onto the
/// tracks with the residual of an ML fit of 3 parameters per point (within 6 % of its floor,
/// 3.5 standard deviations; one seed may miss), and the 3D error doubles with the noise (the
/// noise offsets of one seed scale with its level).
#[test]
fn triangulation_error_grows_linearly_with_noise() {
    let (views, points) = (6, 200);
    let (mut cost, mut ratio) = (vec![], vec![]);
    for seed in 0..50 {
        let run = |sigma: f64| {
            let (cams, pts, tracks) = scene(views, points, sigma, seed);
            let out = triangulate_tracks(&cams, &tracks, &TriangulateOptions::default()).unwrap();
            let xs: Vec<Option<Vec4>> = out.iter().map(|t| t.as_ref().map(|t| t.x)).collect();
            let e: f64 = xs
                .iter()
                .zip(&pts)
                .map(|(x, p)| (dehom3(&x.unwrap()).unwrap() - p).norm_squared())
                .sum();
            let cams: Vec<Option<Mat34>> = cams.into_iter().map(Some).collect();
            let stats = reprojection_stats_of(&cams, &xs, &tracks).unwrap();
            let floor = ml_residual_floor(
                sigma,
                3 * points,
                projective_measurements(stats.observations),
            );
            (stats.normalized_cost_px / floor, (e / points as f64).sqrt())
        };
        let ((c_half, e_half), (c_one, e_one)) = (run(0.5), run(1.0));
        cost.extend([(c_half - 1.0).abs(), (c_one - 1.0).abs()]);
        ratio.push((e_one / e_half - 2.0).abs());
    }
    assert_per_trial(&cost, 0.06, 1, "|reprojection RMS / ML floor − 1|");
    assert_per_trial(&ratio, 0.02, 0, "|3D error ratio (1 px / 0.5 px) − 2|");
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
    let s = arc_scene(3, 12, 0.0, 5);
    for (i, c) in s.cameras.iter().enumerate() {
        let image: Vec<Vec2> = (0..s.points.len())
            .map(|j| s.tracks.get(i, j).unwrap())
            .collect();
        let r = resect_dlt(&s.points, &image).unwrap();
        let p = c.projection();
        assert!(projective_distance(r.p.as_slice(), p.as_slice()) < 1e-9);
        assert!(r.depths.iter().all(|&d| d > 0.0));
        let (m, _) = decompose(&r.p).unwrap();
        assert!((m.k - c.k).norm() < 1e-6 * c.k.norm(), "{} vs {}", m.k, c.k);
    }
}

/// DLT resection from 40 points at σ = 0.5 px, 50 seeds: the camera does not depend on the
/// pixel scale, and the residual is within 30 % of the ML floor of an 11-parameter fit (one
/// seed may miss).
#[test]
fn resection_does_not_depend_on_pixel_scale_and_degrades_gracefully() {
    let (n, sigma) = (40, 0.5);
    let mut cost = vec![];
    for seed in 0..50 {
        let (_, pts, tracks) = scene(2, n, sigma, seed);
        let image: Vec<Vec2> = (0..n).map(|j| tracks.get(0, j).unwrap()).collect();
        let base = resect_dlt(&pts, &image).unwrap();
        for s in [1e-3, 1e3] {
            let scaled: Vec<Vec2> = image.iter().map(|p| p * s).collect();
            let r = resect_dlt(&pts, &scaled).unwrap();
            let t = Mat3::new(1.0 / s, 0.0, 0.0, 0.0, 1.0 / s, 0.0, 0.0, 0.0, 1.0);
            assert!(
                projective_distance((t * r.p).as_slice(), base.p.as_slice()) < 1e-9,
                "seed {seed}, scale {s}"
            );
        }
        let e: f64 = pts
            .iter()
            .zip(&image)
            .map(|(x, u)| {
                let y = base.p * Vec4::new(x.x, x.y, x.z, 1.0);
                (Vec2::new(y.x / y.z, y.y / y.z) - u).norm_squared()
            })
            .sum();
        let rms = (e / (2.0 * n as f64)).sqrt();
        cost.push(rms / ml_residual_floor(sigma, 11, 2 * n));
    }
    assert_per_trial(&cost, 1.3, 1, "resection residual / ML floor");
}

#[test]
fn resection_refuses_coplanar_points_and_too_few() {
    let (_, pts, tracks) = scene(2, 10, 0.0, 2);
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
    for (j, (a, b)) in out.iter().zip(&again).enumerate() {
        assert_eq!(a.is_some(), b.is_some(), "track {j}");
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
