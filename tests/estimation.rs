//! Matching-tensor estimation end to end: robust estimators against gross outliers (protocol J
//! with outliers), degeneracy flags, thread-count independence, and the real Oxford data
//! (house, Merton College I) against the ground-truth cameras.

use mvg::estimate::trifocal::triple_distance_sq;
use mvg::estimate::{estimate_fundamental, estimate_homography, estimate_trifocal};
use mvg::geom::{Mat34, Vec2, Vec4};
use mvg::io::{read_points3d, read_tracks, read_vgg_cameras, TrackFormat};
use mvg::metrics::gfr_fundamental;
use mvg::synth::protocol_j::{inject_outliers, trial, Geometry, Motion, Trial, IMAGE_PX};
use mvg::tensor::fundamental_from_cameras;
use mvg_suite::dataset;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Replaces `fraction` of the correspondences' last-view points by uniform points in the image;
/// returns the outlier mask.
fn corrupt(t: &mut Trial, fraction: f64, seed: u64) -> Vec<bool> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = t.noisy[0].len();
    let mut idx: Vec<usize> = (0..n).collect();
    for k in (1..n).rev() {
        idx.swap(k, rng.random_range(0..=k));
    }
    let mut outlier = vec![false; n];
    let last = t.noisy.len() - 1;
    for &k in &idx[..(fraction * n as f64).round() as usize] {
        outlier[k] = true;
        t.noisy[last][k] = Vec2::new(
            IMAGE_PX * rng.random::<f64>(),
            IMAGE_PX * rng.random::<f64>(),
        );
    }
    outlier
}

/// The method of that name with its default options.
fn named<M: std::str::FromStr>(name: &str) -> M
where
    M::Err: std::fmt::Debug,
{
    name.parse().expect("a method name")
}

fn keep<T: Copy>(v: &[T], mask: &[bool]) -> Vec<T> {
    v.iter()
        .zip(mask)
        .filter(|(_, m)| !**m)
        .map(|(x, _)| *x)
        .collect()
}

#[test]
fn robust_fundamental_reaches_the_outlier_free_optimum() {
    let trials = 25;
    let n = 200;
    let mut clean_gfr = 0.0;
    let mut gfr = [0.0; 2];
    for seed in 0..trials {
        let base = trial(2, Geometry::Strong, Motion::Forward, n, 1.0, 40 + seed).unwrap();
        let opt =
            estimate_fundamental(&base.noisy[0], &base.noisy[1], 1.0, &named("optimal")).unwrap();
        clean_gfr += gfr_fundamental(&opt.model, &base.clean[0], &base.clean[1], 1.0) / 7.0;
        for (k, fraction) in [0.3, 0.5].iter().enumerate() {
            let mut t = base.clone();
            let outlier = corrupt(&mut t, *fraction, seed);
            let est =
                estimate_fundamental(&t.noisy[0], &t.noisy[1], 1.0, &named("robust")).unwrap();
            let inl = est.info.fit.inliers.as_ref().unwrap();
            let found_out = (0..n).filter(|&i| outlier[i] && !inl[i]).count();
            let true_out = outlier.iter().filter(|b| **b).count();
            let wrong_in = (0..n).filter(|&i| outlier[i] && inl[i]).count();
            // An outlier moved along its epipolar line is undetectable; a few may remain.
            assert!(
                found_out as f64 >= 0.9 * true_out as f64,
                "seed {seed}: {found_out}/{true_out}"
            );
            assert!(wrong_in as f64 <= 0.1 * true_out as f64);
            let ci = keep(&t.clean[0], &outlier);
            let cj = keep(&t.clean[1], &outlier);
            gfr[k] += gfr_fundamental(&est.model, &ci, &cj, 1.0) / 7.0;
        }
    }
    let clean = clean_gfr / trials as f64;
    for (k, g) in gfr.iter().enumerate() {
        let mean = g / trials as f64;
        println!(
            "robust F, {} % outliers: GFR/7 = {mean:.3} (outlier-free optimum {clean:.3})",
            [30, 50][k]
        );
        assert!(mean <= clean + 1.5, "{mean} vs {clean}");
    }
}

#[test]
fn robust_trifocal_reaches_the_outlier_free_optimum() {
    let trials = 8;
    let n = 120;
    let gfr_of = |cams: &[Mat34], t: &Trial, mask: &[bool]| -> f64 {
        let cams: [Mat34; 3] = [cams[0], cams[1], cams[2]];
        (0..t.clean[0].len())
            .filter(|&k| !mask[k])
            .map(|k| triple_distance_sq(&cams, &[t.clean[0][k], t.clean[1][k], t.clean[2][k]], 1.0))
            .sum::<f64>()
            / 18.0
    };
    let (mut clean, mut dirty) = (0.0, [0.0; 2]);
    for seed in 0..trials {
        let base = trial(3, Geometry::Strong, Motion::Forward, n, 1.0, 90 + seed).unwrap();
        let opt = estimate_trifocal(
            &base.noisy[0],
            &base.noisy[1],
            &base.noisy[2],
            1.0,
            &named("optimal"),
        )
        .unwrap();
        clean += gfr_of(&opt.info.cameras, &base, &vec![false; n]);
        for (k, fraction) in [0.3, 0.5].iter().enumerate() {
            let mut t = base.clone();
            let outlier = corrupt(&mut t, *fraction, seed);
            let est =
                estimate_trifocal(&t.noisy[0], &t.noisy[1], &t.noisy[2], 1.0, &named("robust"))
                    .unwrap();
            dirty[k] += gfr_of(&est.info.cameras, &t, &outlier);
        }
    }
    let clean = clean / trials as f64;
    for (k, d) in dirty.iter().enumerate() {
        let d = d / trials as f64;
        println!(
            "robust T, {} % outliers: GFR/18 = {d:.3} (outlier-free optimum {clean:.3})",
            [30, 50][k]
        );
        assert!(d <= clean + 1.5, "{d} vs {clean}");
    }
}

/// Protocol J's robust rows in forward motion (nearly collinear centres), at the trials where
/// the robust trifocal estimate used to break down (GFR > 10 ν): its 7-triple linear samples
/// are poor there and the search settled on tensors that explain only part of the inliers, and
/// distances near the epipoles fell into spurious minima. No trial may break down now, and
/// the mean must stay near the optimum on the true inliers.
#[test]
fn robust_trifocal_survives_weak_forward_geometry() {
    let cases: [(f64, u64); 15] = [
        (0.3, 47),
        (0.3, 48),
        (0.3, 50),
        (0.3, 89),
        (0.5, 16),
        (0.5, 29),
        (0.5, 48),
        (0.5, 50),
        (0.5, 55),
        (0.5, 100),
        (0.5, 119),
        (0.5, 170),
        (0.5, 201),
        (0.5, 224),
        (0.5, 283),
    ];
    let (mut robust_sum, mut optimum_sum) = (0.0, 0.0);
    for (fraction, seed) in cases {
        let t = trial(3, Geometry::Strong, Motion::Forward, 100, 1.0, seed).unwrap();
        let mut noisy = t.noisy.clone();
        let inlier = inject_outliers(&mut noisy, fraction, seed);
        let gfr = |cams: &[Mat34]| -> f64 {
            let cams: [Mat34; 3] = [cams[0], cams[1], cams[2]];
            (0..100)
                .filter(|&k| inlier[k])
                .map(|k| {
                    triple_distance_sq(&cams, &[t.clean[0][k], t.clean[1][k], t.clean[2][k]], 1.0)
                })
                .sum::<f64>()
                / 18.0
        };
        let robust =
            estimate_trifocal(&noisy[0], &noisy[1], &noisy[2], 1.0, &named("robust")).unwrap();
        let pick = |v: &[Vec2]| keep(v, &inlier.iter().map(|b| !b).collect::<Vec<_>>());
        let optimum = estimate_trifocal(
            &pick(&noisy[0]),
            &pick(&noisy[1]),
            &pick(&noisy[2]),
            1.0,
            &named("optimal"),
        )
        .unwrap();
        let (r, o) = (gfr(&robust.info.cameras), gfr(&optimum.info.cameras));
        println!(
            "{:.0} % outliers, seed {seed}: robust GFR/18 {r:.3}, optimum {o:.3}",
            100.0 * fraction
        );
        assert!(r <= 10.0, "seed {seed}, {fraction}: robust GFR/18 = {r}");
        robust_sum += r;
        optimum_sum += o;
    }
    let (r, o) = (robust_sum / 15.0, optimum_sum / 15.0);
    assert!(
        r <= 1.5 * o,
        "mean robust GFR/18 {r} against the optimum's {o}"
    );
}

#[test]
fn a_dominant_plane_is_flagged() {
    let t = trial(2, Geometry::Planar, Motion::Forward, 150, 1.0, 3).unwrap();
    let est = estimate_fundamental(&t.noisy[0], &t.noisy[1], 1.0, &named("robust"));
    match est {
        Ok(e) => {
            let d = e.info.degeneracy.as_ref().unwrap();
            assert!(d.dominant_plane, "{d:?}");
            assert!(!e.info.fit.warnings.is_empty());
        }
        Err(err) => assert!(err.is_degenerate(), "{err}"),
    }
    // The homography itself is fine.
    let h = estimate_homography(&t.noisy[0], &t.noisy[1], 1.0, &named("robust")).unwrap();
    assert!(h.info.fit.inliers.unwrap().iter().filter(|b| **b).count() >= 140);
}

#[test]
fn robust_results_do_not_depend_on_the_thread_count() {
    let mut t = trial(2, Geometry::Strong, Motion::Lateral, 300, 1.0, 12).unwrap();
    corrupt(&mut t, 0.4, 1);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                estimate_fundamental(&t.noisy[0], &t.noisy[1], 1.0, &named("robust")).unwrap()
            })
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a.model, b.model);
    assert_eq!(a.info.fit.inliers, b.info.fit.inliers);
}

/// The pairs of `views` seen in both, with the ground-truth projections of their 3D points.
struct RealPair {
    xi: Vec<Vec2>,
    xj: Vec<Vec2>,
    clean_i: Vec<Vec2>,
    clean_j: Vec<Vec2>,
    cameras: Vec<Mat34>,
}

fn real_pair(name: &str, i: usize, j: usize) -> Option<RealPair> {
    let dir = dataset(name)?;
    let (tracks, _) = read_tracks(&dir, TrackFormat::Vgg).unwrap();
    let cameras = read_vgg_cameras(&dir).unwrap();
    let p3d = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| {
            p.file_name()
                .is_some_and(|x| x.to_string_lossy().ends_with("p3d"))
        })
        .unwrap();
    let points = read_points3d(&p3d).unwrap();
    let project = |v: usize, k: usize| {
        let x = points[k];
        let u = cameras[v] * Vec4::new(x.x, x.y, x.z, 1.0);
        Vec2::new(u.x / u.z, u.y / u.z)
    };
    let mut out = RealPair {
        xi: vec![],
        xj: vec![],
        clean_i: vec![],
        clean_j: vec![],
        cameras: cameras.clone(),
    };
    for k in 0..tracks.tracks() {
        if let (Some(a), Some(b)) = (tracks.get(i, k), tracks.get(j, k)) {
            out.xi.push(a);
            out.xj.push(b);
            out.clean_i.push(project(i, k));
            out.clean_j.push(project(j, k));
        }
    }
    Some(out)
}

/// Real data: every F estimator fits the corners at about the ground truth's accuracy, and the
/// optimal and robust ones agree with the ground-truth geometry on its own 3D points to well
/// under a pixel.
#[test]
fn real_pairs_agree_with_the_ground_truth() {
    for (name, i, j) in [("house", 0, 1), ("house", 2, 4), ("merton1", 0, 1)] {
        let Some(p) = real_pair(name, i, j) else {
            continue;
        };
        let f_true = fundamental_from_cameras(&p.cameras[i], &p.cameras[j]);
        let n = p.xi.len() as f64;
        let true_rms = (gfr_fundamental(&f_true, &p.xi, &p.xj, 1.0) / n).sqrt();
        for method in ["8point", "optimal", "robust"] {
            let est = estimate_fundamental(&p.xi, &p.xj, 1.0, &named(method)).unwrap();
            let truth_fit = (gfr_fundamental(&est.model, &p.clean_i, &p.clean_j, 1.0) / n).sqrt();
            println!(
                "{name} {i}-{j} {method}: {} pairs, Sampson RMS {:.4} px (ground-truth F {true_rms:.4}), \
                 ground-truth points off the estimate by {truth_fit:.4} px RMS",
                p.xi.len(),
                est.info.fit.rms_px
            );
            assert!(
                est.info.fit.rms_px <= true_rms * 1.02 + 1e-9,
                "{name} {method}"
            );
            if method != "8point" {
                assert!(truth_fit < 0.5, "{name} {method}: {truth_fit}");
            }
        }
    }
}

/// Real data: the hand-checked corner matches of house (all pairs sharing at least 30 tracks)
/// and merton1 are all true matches with a varied relief, including a few near points well
/// beyond the bulk's depth range. The robust F keeps every one of them: the parallax gate's
/// relief test, which acts only when outliers are expected among the inliers, rejects nothing.
#[test]
fn robust_f_keeps_every_real_match() {
    for name in ["house", "merton1"] {
        let Some(dir) = dataset(name) else {
            continue;
        };
        let (tracks, _) = read_tracks(&dir, TrackFormat::Vgg).unwrap();
        let mut pairs = 0;
        for i in 0..tracks.views() {
            for j in i + 1..tracks.views() {
                let (xi, xj): (Vec<Vec2>, Vec<Vec2>) = (0..tracks.tracks())
                    .filter_map(|k| tracks.get(i, k).zip(tracks.get(j, k)))
                    .unzip();
                if xi.len() < 30 {
                    continue;
                }
                let est = estimate_fundamental(&xi, &xj, 1.0, &named("robust")).unwrap();
                let d = est.info.degeneracy.as_ref().unwrap();
                let kept = est
                    .info
                    .fit
                    .inliers
                    .as_ref()
                    .unwrap()
                    .iter()
                    .filter(|b| **b)
                    .count();
                assert_eq!(d.parallax_gated, 0, "{name} {i}-{j}: {}", d.note);
                assert_eq!(kept, xi.len(), "{name} {i}-{j}");
                pairs += 1;
            }
        }
        println!("{name}: robust F kept every match of {pairs} pairs");
        assert!(pairs >= 3, "{name}: {pairs} pairs");
    }
}

/// Near-planar scenes (1 % relief): the optimal essential matrix starts from the better of the
/// 8-point and 5-point solutions, so it does not inherit the 8-point's ill-conditioning there.
#[test]
fn optimal_essential_handles_near_planar_scenes() {
    let trials = 40;
    let mut sum = 0.0;
    for seed in 0..trials {
        let t = trial(2, Geometry::Weak, Motion::Forward, 100, 1.0, 600 + seed).unwrap();
        let k = t.cameras[0].k;
        let est = mvg::estimate::estimate_essential(
            &t.noisy[0],
            &t.noisy[1],
            &k,
            &k,
            1.0,
            &named("optimal"),
        )
        .unwrap();
        let ki = k.try_inverse().unwrap();
        let f = ki.transpose() * est.model * ki;
        sum += gfr_fundamental(&f, &t.clean[0], &t.clean[1], 1.0) / 5.0;
    }
    let mean = sum / trials as f64;
    println!("optimal E, near-planar, n = 100: GFR/5 = {mean:.3}");
    assert!(mean < 2.5, "GFR/5 = {mean}");
}
