//! The public data sets read through `mvg::io`, checked against the statistics verified in
//! each folder's `SOURCE.txt` (views, tracks, observations, track-length histogram) and against
//! their ground truth (cameras, 3D points).
//!
//! The data live outside the repository (see `mvg_suite::dataset`); a missing set is skipped
//! with a message, or fails under `CI=true`.

use mvg::bundle::{bundle_adjust_projective, BundleOptions};
use mvg::geom::{Mat34, Vec2, Vec4};
use mvg::io::{
    read_dino_cameras, read_points3d, read_tracks, read_vgg_cameras, write_tracks_csv, TrackFormat,
};
use mvg::metrics::reprojection_stats_of;
use mvg::optimize::SolverOptions;
use mvg::triangulate::{triangulate_tracks, TriangulateOptions};
use mvg::Tracks;
use mvg_suite::{dataset, PROJECTIVE_OPTIMA};
use nalgebra::Vector3;
use std::path::{Path, PathBuf};

/// Figures of one data set, copied from its `SOURCE.txt` ("Verified statistics").
struct Expected {
    name: &'static str,
    views: usize,
    tracks: usize,
    observations: usize,
    /// `hist[k]` = number of tracks seen in exactly `k` views.
    histogram: &'static [usize],
}

const VGG_SETS: [Expected; 7] = [
    Expected {
        name: "house",
        views: 10,
        tracks: 672,
        observations: 2846,
        histogram: &[0, 0, 0, 382, 19, 158, 3, 90, 1, 12, 7],
    },
    Expected {
        name: "corridor",
        views: 11,
        tracks: 737,
        observations: 4035,
        histogram: &[0, 0, 0, 341, 0, 146, 0, 88, 0, 58, 0, 104],
    },
    Expected {
        name: "merton1",
        views: 3,
        tracks: 717,
        observations: 1675,
        histogram: &[0, 0, 476, 241],
    },
    Expected {
        name: "merton2",
        views: 3,
        tracks: 475,
        observations: 1117,
        histogram: &[0, 0, 308, 167],
    },
    Expected {
        name: "merton3",
        views: 3,
        tracks: 575,
        observations: 1277,
        histogram: &[1, 8, 429, 137],
    },
    Expected {
        name: "library",
        views: 3,
        tracks: 667,
        observations: 1416,
        histogram: &[0, 0, 585, 82],
    },
    Expected {
        name: "wadham",
        views: 5,
        tracks: 1331,
        observations: 3019,
        histogram: &[0, 0, 1052, 215, 50, 14],
    },
];

/// Mean distance (px) between each p3d point projected by its view's P and its matched corner,
/// from the "GT check" of each VGG `SOURCE.txt` (given to 3 decimals).
const VGG_MEAN_REPROJECTION_PX: [(&str, f64); 7] = [
    ("house", 0.372),
    ("corridor", 0.385),
    ("merton1", 0.139),
    ("merton2", 0.181),
    ("merton3", 0.162),
    ("library", 0.184),
    ("wadham", 0.156),
];

/// The dinosaur histogram of `SOURCE.txt`, padded with zeros to 36 views.
fn dinosaur_histogram() -> Vec<usize> {
    let mut h = vec![
        0, 0, 2300, 1167, 584, 375, 221, 141, 88, 44, 26, 15, 14, 5, 2, 0, 0, 0, 0, 0, 0, 1,
    ];
    h.resize(37, 0);
    h
}

/// The trimmed-dinosaur histogram. `SOURCE.txt` states only that every track is seen in 7..21
/// frames (checked separately); these counts were tallied from `rotdino.M_inliers.txt` by an
/// independent script (pairs of rows, `0 0` = missing) and sum to 319 tracks, 2651 observations.
fn trimmed_histogram() -> Vec<usize> {
    let mut h = vec![0; 37];
    for (k, c) in [
        (7, 135),
        (8, 84),
        (9, 40),
        (10, 24),
        (11, 15),
        (12, 14),
        (13, 4),
        (14, 2),
        (21, 1),
    ] {
        h[k] = c;
    }
    h
}

#[track_caller]
fn check_counts(
    t: &Tracks,
    name: &str,
    views: usize,
    tracks: usize,
    observations: usize,
    histogram: &[usize],
) {
    assert_eq!(t.views(), views, "{name}: views");
    assert_eq!(t.tracks(), tracks, "{name}: tracks");
    assert_eq!(t.observations(), observations, "{name}: observations");
    assert_eq!(
        t.length_histogram(),
        histogram,
        "{name}: track-length histogram"
    );
}

/// Read `path` in `format` and through `auto`, check that auto chose `format` and read the same.
fn read_both(path: &Path, format: TrackFormat) -> Tracks {
    let (t, used) = read_tracks(path, format).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(used, format);
    let (t_auto, detected) =
        read_tracks(path, TrackFormat::Auto).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(detected, format, "auto detection of {}", path.display());
    assert_eq!(t_auto, t, "auto read of {}", path.display());
    t
}

/// The `*nview-corners` file of a VGG folder.
fn nview_file(folder: &Path) -> PathBuf {
    let mut found: Vec<PathBuf> = std::fs::read_dir(folder)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.ends_with("nview-corners"))
        })
        .collect();
    assert_eq!(
        found.len(),
        1,
        "one nview-corners file in {}",
        folder.display()
    );
    found.remove(0)
}

#[test]
fn vgg_sets_match_their_statistics() {
    for e in &VGG_SETS {
        let Some(dir) = dataset(e.name) else { continue };
        let t = read_both(&dir, TrackFormat::Vgg);
        check_counts(&t, e.name, e.views, e.tracks, e.observations, e.histogram);
        // The nview-corners file itself reads the same, explicitly and through auto.
        let t_file = read_both(&nview_file(&dir), TrackFormat::Vgg);
        assert_eq!(t_file, t, "{}: folder and nview file", e.name);
    }
}

/// Projection of the `p3d` points with the `*.P` cameras lands on the corners.
#[test]
fn vgg_ground_truth_projects_onto_the_corners() {
    for (e, (name, expected_mean)) in VGG_SETS.iter().zip(VGG_MEAN_REPROJECTION_PX) {
        assert_eq!(e.name, name);
        let Some(dir) = dataset(name) else { continue };
        let (t, _) = read_tracks(&dir, TrackFormat::Vgg).unwrap();
        let ps = read_vgg_cameras(&dir).unwrap();
        assert_eq!(ps.len(), e.views, "{name}: one camera per view");
        let p3d = std::fs::read_dir(&dir)
            .unwrap()
            .map(|f| f.unwrap().path())
            .find(|p| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n == "p3d" || n.ends_with(".p3d"))
            })
            .unwrap_or_else(|| panic!("{name}: no p3d file"));
        let xs = read_points3d(&p3d).unwrap();
        assert_eq!(xs.len(), e.tracks, "{name}: one 3D point per track");
        let errors = reprojection_errors(&t, &ps, |j| Some(xs[j]));
        assert_eq!(errors.len(), e.observations);
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        println!("{name}: mean reprojection of p3d {mean:.4} px (SOURCE.txt {expected_mean})");
        assert!(
            (mean - expected_mean).abs() < 0.0015,
            "{name}: mean reprojection {mean:.4} px, SOURCE.txt says {expected_mean}"
        );
    }
}

#[test]
fn house_cameras() {
    let Some(dir) = dataset("house") else { return };
    let ps = read_vgg_cameras(&dir).unwrap();
    assert_eq!(ps.len(), 10);
    // house.000.P, first and last entries as written in the file (more digits than an f64 holds).
    assert_eq!(
        ps[0][(0, 0)],
        "-667.1324398703851557".parse::<f64>().unwrap()
    );
    assert_eq!(
        ps[0][(2, 3)],
        "0.016977709775627819466".parse::<f64>().unwrap()
    );
    assert_eq!(read_vgg_cameras(&nview_file(&dir)).unwrap(), ps);
}

#[test]
fn dinosaur_viff() {
    let Some(dir) = dataset("dinosaur") else {
        return;
    };
    let t = read_both(&dir.join("points.txt"), TrackFormat::Viff);
    check_counts(&t, "dinosaur", 36, 4983, 16432, &dinosaur_histogram());
    // First row of points.txt: "405.60  20.31 409.71  24.43  -1.00  -1.00 ..."
    assert_eq!(t.get(0, 0), Some(Vec2::new(405.60, 20.31)));
    assert_eq!(t.get(1, 0), Some(Vec2::new(409.71, 24.43)));
    assert_eq!(t.get(2, 0), None);

    let ps = read_dino_cameras(&dir.join("dino_Ps.txt")).unwrap();
    assert_eq!(ps.len(), 36);
    // SOURCE.txt: tracks seen in >= 2 frames triangulated by linear DLT from these cameras
    // reproject with a mean of 0.468 px and a median of 0.213 px over all 16432 observations
    // (with ~1.3 % gross mismatches); every track is seen at least twice.
    // The library (standardized, reweighted) must do at least as well as that plain DLT, to
    // the rounding of the published figures.
    let (mean, median, rms) = triangulated_reprojection(&t, &ps, 16432);
    println!("dinosaur: library mean {mean:.4} px, median {median:.4} px, RMS {rms:.4} px");
    assert!(
        mean <= 0.468 + 5e-4 && median <= 0.213 + 5e-4 && rms <= 1.76 + 5e-3,
        "dinosaur: library {mean:.4} / {median:.4} / {rms:.4} px; SOURCE.txt DLT 0.468 / 0.213 / 1.76"
    );
}

#[test]
fn dinosaur_trimmed_matrix() {
    let Some(dir) = dataset("dinosaur_trimmed") else {
        return;
    };
    let t = read_both(&dir.join("rotdino.M_inliers.txt"), TrackFormat::Matrix);
    check_counts(&t, "dinosaur_trimmed", 36, 319, 2651, &trimmed_histogram());
    assert!(
        (0..t.tracks()).all(|j| (7..=21).contains(&t.track_length(j))),
        "every track seen in 7..21 frames"
    );
    // First entry of the file: 4.0165000e+002 (x), and row 2 starts the y coordinates.
    assert_eq!(t.get(0, 0).map(|p| p.x), Some(401.65));

    // The same tracks are rows of the full dinosaur file, so its cameras apply (SOURCE.txt:
    // mean 0.530 px, median 0.332 px by linear triangulation, over all 2651 observations).
    let Some(dino) = dataset("dinosaur") else {
        return;
    };
    let ps = read_dino_cameras(&dino.join("dino_Ps.txt")).unwrap();
    let (mean, median, rms) = triangulated_reprojection(&t, &ps, 2651);
    println!("dinosaur_trimmed: library mean {mean:.4} px, median {median:.4} px, RMS {rms:.4} px");
    assert!(
        mean <= 0.530 + 5e-4 && median <= 0.332 + 5e-4 && rms <= 1.69 + 5e-3,
        "dinosaur_trimmed: library {mean:.4} / {median:.4} / {rms:.4} px; SOURCE.txt DLT 0.530 / 0.332 / 1.69"
    );
}

#[test]
fn house_round_trips_through_csv() {
    let Some(dir) = dataset("house") else { return };
    let (t, _) = read_tracks(&dir, TrackFormat::Auto).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let csv = tmp.path().join("house.csv");
    write_tracks_csv(&csv, &t).unwrap();
    let (back, used) = read_tracks(&csv, TrackFormat::Auto).unwrap();
    assert_eq!(used, TrackFormat::Csv);
    assert_eq!(back, t);
}

/// Pixel distances between observations and the projections of `point(track)`.
fn reprojection_errors(
    t: &Tracks,
    ps: &[Mat34],
    point: impl Fn(usize) -> Option<Vector3<f64>>,
) -> Vec<f64> {
    let mut out = Vec::new();
    for j in 0..t.tracks() {
        let Some(x) = point(j) else { continue };
        let xh = Vec4::new(x.x, x.y, x.z, 1.0);
        for (i, obs) in t.track_observations(j) {
            let u = ps[i] * xh;
            out.push((Vec2::new(u.x / u.z, u.y / u.z) - obs).norm());
        }
    }
    out
}

/// The library's linear triangulation ([`triangulate_tracks`], default options: every track
/// seen in at least two views), then the mean and median Euclidean reprojection error
/// ([`reprojection_stats_of`]) over all observations of those tracks, which must number
/// `observations` (the set the `SOURCE.txt` figures were computed on): no track seen twice may
/// fail to triangulate, and no observation may be skipped as projecting to infinity.
fn triangulated_reprojection(t: &Tracks, ps: &[Mat34], observations: usize) -> (f64, f64, f64) {
    let opts = TriangulateOptions::default();
    assert_eq!(
        opts.min_views, 2,
        "SOURCE.txt triangulates tracks seen >= 2 times"
    );
    let triangulated = triangulate_tracks(ps, t, &opts).unwrap();
    let seen_twice: Vec<usize> = (0..t.tracks())
        .filter(|&j| t.track_length(j) >= 2)
        .collect();
    let expected_obs: usize = seen_twice.iter().map(|&j| t.track_length(j)).sum();
    assert_eq!(
        expected_obs, observations,
        "observations of tracks seen >= 2 times"
    );
    for &j in &seen_twice {
        assert!(triangulated[j].is_some(), "track {j} was not triangulated");
    }
    let points: Vec<Option<Vec4>> = triangulated
        .iter()
        .map(|p| p.as_ref().map(|p| p.x))
        .collect();
    let cams: Vec<Option<Mat34>> = ps.iter().copied().map(Some).collect();
    let stats = reprojection_stats_of(&cams, &points, t).unwrap();
    assert_eq!(
        (stats.observations, stats.at_infinity),
        (observations, 0),
        "observations counted"
    );
    (
        stats.mean_error_px,
        stats.median_error_px,
        stats.rms_point_px,
    )
}

/// Projective bundle adjustment ([`bundle_adjust_projective`]) from the ground-truth cameras
/// and the linear triangulation reaches the best-known projective optimum of every set
/// (Hong, Zach, Fitzgibbon & Cipolla, ECCV 2016, Table 7, as re-derived independently), in
/// `normalized_cost_px = sqrt(E / 2V)` over the observations of the tracks seen in ≥ 2 views,
/// with squared loss: the optimizer's minimum agrees with the reference to 10⁻⁵ relative.
#[test]
fn bundle_adjustment_from_the_ground_truth_reaches_the_best_known_optima() {
    for (name, file, best) in PROJECTIVE_OPTIMA {
        let Some(dir) = dataset(name) else { continue };
        let (t, ps) = if file.is_empty() {
            (
                read_tracks(&dir, TrackFormat::Vgg).unwrap().0,
                read_vgg_cameras(&dir).unwrap(),
            )
        } else {
            // Both dinosaur sets are tracks of the full sequence, whose cameras apply.
            let Some(dino) = dataset("dinosaur") else {
                continue;
            };
            let (t, _) = read_tracks(&dir.join(file), TrackFormat::Auto).unwrap();
            (t, read_dino_cameras(&dino.join("dino_Ps.txt")).unwrap())
        };
        let points = triangulate_tracks(&ps, &t, &TriangulateOptions::default()).unwrap();
        let kept: Vec<usize> = (0..t.tracks()).filter(|&j| points[j].is_some()).collect();
        let mut seen_twice = Tracks::new(t.views(), kept.len());
        for (k, &j) in kept.iter().enumerate() {
            for (i, x) in t.track_observations(j) {
                seen_twice.set(i, k, x);
            }
        }
        let start: Vec<Vec4> = kept
            .iter()
            .map(|&j| points[j].as_ref().unwrap().x)
            .collect();
        let opts = BundleOptions {
            solver: SolverOptions {
                max_iterations: 300,
                ..SolverOptions::default()
            },
            ..BundleOptions::default()
        };
        let (_, report) = bundle_adjust_projective(&ps, &start, &seen_twice, &opts).unwrap();
        let cost = report.stats.normalized_cost_px;
        println!(
            "{name}: {cost:.6} px (best known {best:.6}), {} iterations",
            report.optimizer.iterations
        );
        assert!(
            (cost / best - 1.0).abs() < 1e-5,
            "{name}: {cost:.6} px against the best-known {best:.6}"
        );
    }
}
