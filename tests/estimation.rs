//! Matching-tensor estimation end to end: robust estimators against gross outliers (protocol J
//! with outliers), degeneracy flags, thread-count independence, and the real Oxford data
//! (house, Merton College I) against the ground-truth cameras.

use mvg::estimate::robust::{chi2_quantile, GateRules};
use mvg::estimate::trifocal::triple_distance_sq;
use mvg::estimate::{estimate_fundamental, estimate_homography, estimate_trifocal};
use mvg::geom::{Mat34, Vec2, Vec4};
use mvg::io::{read_points3d, read_tracks, read_vgg_cameras, TrackFormat};
use mvg::metrics::gfr_fundamental;
use mvg::synth::protocol_j::{inject_outliers, trial, Geometry, Motion, Trial};
use mvg::tensor::fundamental_from_cameras;
use mvg::testing::{
    assert_count_failing, assert_median_in, assert_per_trial, same_for_thread_counts, THREAD_COUNTS,
};
use mvg_suite::dataset;
use mvg_suite::tables::robust_fundamental;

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

/// The sum over the true inliers (`inlier[k]`) of the squared distances of the noise-free
/// triples to the trifocal geometry of `cams`, per degree of freedom (GFR/18).
fn trifocal_gfr(cams: &[Mat34], t: &Trial, inlier: &[bool]) -> f64 {
    let cams: [Mat34; 3] = [cams[0], cams[1], cams[2]];
    (0..t.clean[0].len())
        .filter(|&k| inlier[k])
        .map(|k| triple_distance_sq(&cams, &[t.clean[0][k], t.clean[1][k], t.clean[2][k]], 1.0))
        .sum::<f64>()
        / 18.0
}

/// Protocol J (forward motion, 200 pairs) with 30 % and 50 % gross outliers, 50 seeds: on each
/// seed the robust F finds at least 90 % of the outliers and keeps at most 10 % of them (an
/// outlier moved along its epipolar line is undetectable), and its GFR over the true inliers
/// stays below χ²₇'s 0.999 quantile, the bound of an ML fit to the true inliers alone; one seed
/// of 50 may miss each.
#[test]
fn robust_fundamental_reaches_the_outlier_free_optimum() {
    let n = 200;
    for fraction in [0.3, 0.5] {
        let (mut gfr, mut detected) = (vec![], vec![]);
        for seed in 0..50 {
            let t = trial(2, Geometry::Strong, Motion::Forward, n, 1.0, 40 + seed).unwrap();
            let mut noisy = t.noisy.clone();
            let inlier = inject_outliers(&mut noisy, fraction, seed);
            let est = estimate_fundamental(&noisy[0], &noisy[1], 1.0, &named("robust")).unwrap();
            let kept = est.info.fit.inliers.as_ref().unwrap();
            let true_out = inlier.iter().filter(|b| !**b).count() as f64;
            let found_out = (0..n).filter(|&i| !inlier[i] && !kept[i]).count() as f64;
            let wrong_in = (0..n).filter(|&i| !inlier[i] && kept[i]).count() as f64;
            detected.push(found_out >= 0.9 * true_out && wrong_in <= 0.1 * true_out);
            let not_outlier: Vec<bool> = inlier.iter().map(|b| !b).collect();
            let (ci, cj) = (
                keep(&t.clean[0], &not_outlier),
                keep(&t.clean[1], &not_outlier),
            );
            gfr.push(gfr_fundamental(&est.model, &ci, &cj, 1.0));
        }
        let what = format!("robust F, {:.0} % outliers", 100.0 * fraction);
        assert_count_failing(&detected, 1, &format!("{what}: outliers detected"));
        assert_per_trial(&gfr, chi2_quantile(7, 0.999), 1, &format!("{what}: GFR"));
    }
}

/// Protocol J's robust trifocal rows (three views, forward motion: nearly collinear centres,
/// 100 triples) with 30 % and 50 % gross outliers, over seeds 0..50 of each fraction plus the
/// seeds where the estimate used to break down (GFR/18 > 10): its 7-triple linear samples are
/// poor there and the search settled on tensors that explain only part of the inliers, and
/// distances near the epipoles fell into spurious minima. No trial may break down; on each,
/// the GFR over the true inliers stays below χ²₁₈'s 0.999 quantile (the bound of an ML fit to
/// the true inliers alone) and within that quantile of the optimum on the true inliers (one
/// trial may miss each).
#[test]
fn robust_trifocal_reaches_the_outlier_free_optimum() {
    let used_to_break: [(f64, &[u64]); 2] =
        [(0.3, &[89]), (0.5, &[55, 100, 119, 170, 201, 224, 283])];
    for (fraction, extra) in used_to_break {
        let (mut robust, mut excess) = (vec![], vec![]);
        for seed in (0..50).chain(extra.iter().copied()) {
            let t = trial(3, Geometry::Strong, Motion::Forward, 100, 1.0, seed).unwrap();
            let mut noisy = t.noisy.clone();
            let inlier = inject_outliers(&mut noisy, fraction, seed);
            let est =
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
            let r = trifocal_gfr(&est.info.cameras, &t, &inlier);
            let o = trifocal_gfr(&optimum.info.cameras, &t, &inlier);
            robust.push(r);
            excess.push(18.0 * (r - o));
        }
        let what = format!("robust T, {:.0} % outliers", 100.0 * fraction);
        assert_per_trial(&robust, 10.0, 0, &format!("{what}: GFR/18"));
        let gfr: Vec<f64> = robust.iter().map(|r| 18.0 * r).collect();
        assert_per_trial(&gfr, chi2_quantile(18, 0.999), 1, &format!("{what}: GFR"));
        assert_per_trial(
            &excess,
            chi2_quantile(18, 0.999),
            1,
            &format!("{what}: robust GFR − optimal GFR"),
        );
    }
}

/// Protocol J on a plane (forward motion, 150 pairs) with 20 % gross outliers, 50 seeds: the
/// robust F flags the dominant plane with a warning, and the robust homography keeps at least
/// 95 % of the true inliers and at most 2 % of the outliers (one seed may miss either).
#[test]
fn a_dominant_plane_is_flagged() {
    let n = 150;
    let (mut flagged, mut found) = (vec![], vec![]);
    for seed in 0..50 {
        let t = trial(2, Geometry::Planar, Motion::Forward, n, 1.0, 3 + seed).unwrap();
        let mut noisy = t.noisy.clone();
        let inlier = inject_outliers(&mut noisy, 0.2, seed);
        let f = estimate_fundamental(&noisy[0], &noisy[1], 1.0, &named("robust")).unwrap();
        let d = f.info.degeneracy.as_ref().unwrap();
        flagged.push(d.dominant_plane && !f.info.fit.warnings.is_empty());
        let h = estimate_homography(&noisy[0], &noisy[1], 1.0, &named("robust")).unwrap();
        let kept = h.info.fit.inliers.unwrap();
        let true_in = inlier.iter().filter(|b| **b).count() as f64;
        let kept_in = (0..n).filter(|&k| inlier[k] && kept[k]).count() as f64;
        let kept_out = (0..n).filter(|&k| !inlier[k] && kept[k]).count() as f64;
        found.push(kept_in >= 0.95 * true_in && kept_out <= 0.02 * (n as f64 - true_in));
    }
    assert_count_failing(&flagged, 1, "robust F: dominant plane flagged");
    assert_count_failing(&found, 1, "robust H: inliers kept, outliers refused");
}

#[test]
fn robust_results_do_not_depend_on_the_thread_count() {
    let t = trial(2, Geometry::Strong, Motion::Lateral, 300, 1.0, 12).unwrap();
    let mut noisy = t.noisy.clone();
    inject_outliers(&mut noisy, 0.4, 1);
    same_for_thread_counts(&THREAD_COUNTS, || {
        let e = estimate_fundamental(&noisy[0], &noisy[1], 1.0, &named("robust")).unwrap();
        (e.model, e.info.fit.inliers)
    });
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
        // (method, bound on the RMS distance of the ground-truth points to the estimate): the
        // linear estimate is only held to fit the corners.
        for (method, truth_bound) in [("8point", f64::INFINITY), ("optimal", 0.5), ("robust", 0.5)]
        {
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
            assert!(truth_fit < truth_bound, "{name} {method}: {truth_fit}");
        }
    }
}

/// Real data: the hand-checked corner matches of house (all pairs sharing at least 30 tracks)
/// and merton1 are all true matches with a varied relief, including a few near points well
/// beyond the bulk's depth range. The orientation test rejects none of them; the default rules'
/// relief test at most 4 % of a pair's (measured up to 3.0 %, house 1–2). The inliers, taken at
/// the noise level of the consensus (below the 1 px given: 0.16–0.87 px on these 38 pairs),
/// leave out only those and the tail of the real residuals, which is heavier than the
/// Gaussian's 1 % beyond the χ²₁(0.99) threshold: at most 12 % of a pair's matches (measured
/// up to 8.8 % with the orientation test, 10.1 % with the default rules, house 2–7 and 1–2).
#[test]
fn robust_f_gates_few_real_matches() {
    const MOST_LEFT_OUT: f64 = 0.12;
    const MOST_GATED: f64 = 0.04;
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
                for rules in [GateRules::Cheirality, GateRules::DepthAndRelief] {
                    let method = robust_fundamental(0, rules);
                    let est = estimate_fundamental(&xi, &xj, 1.0, &method).unwrap();
                    let d = est.info.degeneracy.as_ref().unwrap();
                    let kept = est.info.fit.inliers.as_ref().unwrap();
                    let kept = kept.iter().filter(|b| **b).count();
                    let gated = d.parallax_gated as f64 / xi.len() as f64;
                    let left_out = (xi.len() - kept) as f64 / xi.len() as f64;
                    let sigma = est.info.fit.consensus_sigma_px.unwrap();
                    println!(
                        "{name} {i}-{j} {}: {gated:.3} gated, {left_out:.3} left out, σ {sigma:.3} px",
                        rules.name()
                    );
                    if rules == GateRules::Cheirality {
                        assert_eq!(d.parallax_gated, 0, "{name} {i}-{j}: {}", d.note);
                    }
                    assert!(gated <= MOST_GATED, "{name} {i}-{j}: {}", d.note);
                    assert!(left_out <= MOST_LEFT_OUT, "{name} {i}-{j}: {left_out}");
                }
                pairs += 1;
            }
        }
        println!("{name}: {pairs} pairs");
        assert!(pairs >= 3, "{name}: {pairs} pairs");
    }
}

/// Near-planar scenes (1 % relief, 100 pairs), 50 seeds: the optimal essential matrix starts
/// from the better of the 8-point and 5-point solutions, so it does not inherit the 8-point's
/// ill-conditioning there. Each trial's GFR stays below χ²₅'s 0.999 quantile (two of 50 may
/// exceed it) and the median GFR/5 is near χ²₅'s 0.87.
#[test]
fn optimal_essential_handles_near_planar_scenes() {
    let mut gfr = vec![];
    for seed in 0..50 {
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
        gfr.push(gfr_fundamental(&f, &t.clean[0], &t.clean[1], 1.0));
    }
    assert_per_trial(&gfr, chi2_quantile(5, 0.999), 2, "GFR");
    let per_dof: Vec<f64> = gfr.iter().map(|g| g / 5.0).collect();
    assert_median_in(&per_dof, 0.5, 1.3, "GFR/5");
}
