//! End-to-end checks and measurements of the line stage: protocol C (Triggs CVPR'96: points
//! and lines in the cube `[−1, 1]³`, 10 cameras on a 90° arc of radius 2, ±1 px) and the
//! Oxford model house.
//!
//! Each reconstruction: estimated `F` (8-point, pixels, moved to the standardized frames) or
//! trifocal tensors (algebraic, likewise), point depths and line via-points chained through
//! the same links, the joint matrix `[W_P | W_L]` balanced and factorized by SVD, optionally
//! one refinement iteration (points: the component of `P X` along `x`; lines: the
//! reprojected via-points moved onto the measured lines). Errors: the 3D distance of the true
//! segment endpoints to the reconstructed line after least-squares projective alignment on
//! the points, and the image distance (px) of the measured segment endpoints to the
//! reprojected lines.
//!
//! ```sh
//! cargo run --release --example line_factorization_tables
//! ```
//!
//! Runs the two exactness checks (noise-free protocol C, the house's reprojection bounds) and
//! prints the protocol C and house tables.

use faer::Mat;
use mvg::error::Result;
use mvg::estimate::trifocal::{transform_trifocal, trifocal_algebraic, TrifocalFeatures};
use mvg::estimate::{estimate_fundamental, FundamentalMethod};
use mvg::factorize::balance::BalanceOptions;
use mvg::factorize::depths::{chain_depths, chain_links, ChainPolicy, DepthChain, DepthLink};
use mvg::factorize::lines::*;
use mvg::factorize::rank4::{rank4_factorize, Rank4Method};
use mvg::geom::{hom, Mat3, Mat34, Mat4, Vec2, Vec3, Vec4};
use mvg::io::LineTracks;
use mvg::metrics::align_projective;
use mvg::standardize::{unit_box_for_size, unit_norm, ImageTransform};
use mvg::tracks::Tracks;
use nalgebra::{DMatrix, Vector3};
use std::path::PathBuf;

/// How the via-points and depths are transferred.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Method {
    /// Fundamental matrices, `key → every view`.
    FParallel,
    /// Fundamental matrices, `0 → 1 → … → m−1`.
    FSerial,
    /// Trifocal tensors, `key → every view` (third view: the next one).
    TParallel,
    /// Trifocal tensors, serial.
    TSerial,
}

impl Method {
    const ALL: [Method; 4] = [
        Method::FParallel,
        Method::FSerial,
        Method::TParallel,
        Method::TSerial,
    ];

    fn name(&self) -> &'static str {
        match self {
            Method::FParallel => "parallel F",
            Method::FSerial => "serial F",
            Method::TParallel => "parallel trifocal",
            Method::TSerial => "serial trifocal",
        }
    }

    fn policy(&self) -> ChainPolicy {
        match self {
            Method::FParallel | Method::TParallel => ChainPolicy::Parallel { key: 0 },
            Method::FSerial | Method::TSerial => ChainPolicy::Serial,
        }
    }
}

/// The links of one method, estimated from the pixel point tracks of the block's views.
enum Links {
    F(Vec<DepthLink>),
    T(Vec<TrifocalLink>),
}

/// Pixel matches of tracks seen in all of `views` (global view numbers).
fn common_matches(tracks: &Tracks, views: &[usize]) -> Vec<Vec<Vec2>> {
    let seen: Vec<usize> = (0..tracks.tracks())
        .filter(|&p| views.iter().all(|&v| tracks.get(v, p).is_some()))
        .collect();
    views
        .iter()
        .map(|&v| seen.iter().filter_map(|&p| tracks.get(v, p)).collect())
        .collect()
}

/// `F_ji` in the standardized frames: `x_j'ᵀ T_j⁻ᵀ F T_i⁻¹ x_i' = 0`.
fn standardized_f(f: &Mat3, ti: &ImageTransform, tj: &ImageTransform) -> Mat3 {
    tj.t_inv.transpose() * f * ti.t_inv
}

fn estimate_links(
    method: Method,
    tracks: &Tracks,
    views: &[usize],
    transforms: &[ImageTransform],
    f_method: &str,
) -> Result<Links> {
    let m = views.len();
    let f_method: FundamentalMethod = f_method.parse()?;
    match method {
        Method::FParallel | Method::FSerial => {
            let pairs = chain_links(m, method.policy())?;
            let links = pairs
                .iter()
                .map(|&(i, j)| {
                    let x = common_matches(tracks, &[views[i], views[j]]);
                    let f = estimate_fundamental(&x[0], &x[1], 1.0, &f_method)?.model;
                    DepthLink::from_fundamental(
                        i,
                        j,
                        standardized_f(&f, &transforms[i], &transforms[j]),
                    )
                })
                .collect::<Result<Vec<_>>>()?;
            Ok(Links::F(links))
        }
        Method::TParallel | Method::TSerial => {
            let triples = trifocal_chain_links(m, method.policy())?;
            let links = triples
                .iter()
                .map(|&(i, j, k)| {
                    let x = common_matches(tracks, &[views[i], views[j], views[k]]);
                    let features = TrifocalFeatures {
                        points: (0..x[0].len())
                            .map(|p| [x[0][p], x[1][p], x[2][p]])
                            .collect(),
                        ..TrifocalFeatures::default()
                    };
                    let t = trifocal_algebraic(&features)?;
                    let t = transform_trifocal(
                        &t,
                        &transforms[i].t,
                        &transforms[j].t,
                        &transforms[k].t,
                    );
                    TrifocalLink::from_tensor(i, j, k, t)
                })
                .collect::<Result<Vec<_>>>()?;
            Ok(Links::T(links))
        }
    }
}

/// A standardized complete block of points and lines.
struct Data {
    /// `x[k][p]`: point `p` in block view `k`, standardized, unit norm.
    x: Vec<Vec<Vec3>>,
    /// The lines of the block.
    lines: LineBlock,
    /// The standardizing transforms of the block views.
    transforms: Vec<ImageTransform>,
    /// Pixel segments `[k][q]` of the block's lines.
    segments: Vec<Vec<[Vec2; 2]>>,
}

impl Data {
    fn new(
        points: &Tracks,
        point_ids: &[usize],
        lines: &LineTracks,
        views: &[usize],
        line_ids: &[usize],
        transforms: Vec<ImageTransform>,
    ) -> Result<Self> {
        let x = views
            .iter()
            .zip(&transforms)
            .map(|(&v, t)| {
                point_ids
                    .iter()
                    .map(|&p| unit_norm(&t.apply(&points.get_hom(v, p).unwrap_or_default())))
                    .collect()
            })
            .collect();
        let block = standardized_line_block(lines, views, line_ids, &transforms)?;
        let segments = views
            .iter()
            .map(|&v| {
                line_ids
                    .iter()
                    .filter_map(|&l| lines.segment(v, l))
                    .collect()
            })
            .collect();
        Ok(Data {
            x,
            lines: block,
            transforms,
            segments,
        })
    }
}

/// A reconstruction of a block.
struct Recon {
    /// Standardized cameras of the block views.
    cameras: Vec<Mat34>,
    /// Points, one per point column.
    points: Vec<Vec4>,
    /// `(block line index, 3D line)` of the reconstructed (kept) lines.
    lines: Vec<(usize, [Vec4; 2])>,
    /// Per block line, the conditioning of its transfer.
    conditioning: Vec<LineConditioning>,
}

fn point_block(x: &[Vec<Vec3>], chain: &DepthChain) -> Mat<f64> {
    let (m, n) = (x.len(), x[0].len());
    Mat::from_fn(3 * m, n, |r, p| {
        chain.depths[(r / 3, p)] * x[r / 3][p][r % 3]
    })
}

/// Transfer, join, factorize and refine `iterations` times.
fn reconstruct(data: &Data, links: &Links, drop_flagged: bool, iterations: usize) -> Result<Recon> {
    let root = 0;
    let via = data.lines.root_via_points(root);
    let opts = LineTransferOptions::default();
    let (chain, transfer) = match links {
        Links::F(l) => (
            chain_depths(&data.x, root, l)?,
            transfer_lines(&data.lines.image_lines, &via, root, l, &opts),
        ),
        Links::T(l) => (
            chain_depths_trifocal(&data.x, root, l)?,
            transfer_lines_trifocal(&data.lines.image_lines, &via, root, l, &opts),
        ),
    };
    let kept: Vec<usize> = if drop_flagged {
        transfer.kept()
    } else {
        (0..transfer.lines()).collect()
    };
    let kept_lines: Vec<Vec<Vec3>> = data
        .lines
        .image_lines
        .iter()
        .map(|v| kept.iter().map(|&q| v[q]).collect())
        .collect();
    let bal = BalanceOptions::default();
    let mut wp = point_block(&data.x, &chain);
    let mut wl = transfer.select(&kept)?;
    let n = wp.ncols();
    let mut f;
    let mut it = 0;
    loop {
        let joint = join_points_and_lines(wp.as_ref(), wl.as_ref(), Some(&bal))?;
        f = rank4_factorize(joint.w.as_ref(), Rank4Method::Svd)?;
        if it == iterations {
            break;
        }
        it += 1;
        let reproj = &f.p * f.x.subcols(0, n);
        wp = Mat::from_fn(wp.nrows(), n, |r, p| {
            let (i, c) = (r / 3, r % 3);
            let xi = data.x[i][p];
            let y = Vec3::new(
                reproj[(3 * i, p)],
                reproj[(3 * i + 1, p)],
                reproj[(3 * i + 2, p)],
            );
            xi.dot(&y) / xi.norm_squared() * xi[c]
        });
        let via_cols = f.x.subcols(n, 2 * kept.len());
        wl = corrected_via_points(
            f.p.as_ref(),
            via_cols,
            &kept_lines,
            LineCorrection::Homogeneous,
        );
    }
    let cameras = cameras_from_stack(f.p.as_ref());
    let points = (0..n).map(|p| Vec4::from_fn(|r, _| f.x[(r, p)])).collect();
    let lines = lines_from_structure(f.x.as_ref(), n, kept.len());
    Ok(Recon {
        cameras,
        points,
        lines: kept.into_iter().zip(lines).collect(),
        conditioning: transfer.conditioning,
    })
}

/// Distance of the Euclidean point `a` from the 3D line through the homogeneous points `u`,
/// `v` (Plücker: direction `d = u₄ v̄ − v₄ ū`, moment `μ = ū × v̄`, distance
/// `‖a × d − μ‖ / ‖d‖`; points at infinity allowed).
fn point_line_distance(a: &Vector3<f64>, u: &Vec4, v: &Vec4) -> f64 {
    let (ub, vb) = (u.xyz(), v.xyz());
    let d = vb * u[3] - ub * v[3];
    let mu = ub.cross(&vb);
    (a.cross(&d) - mu).norm() / d.norm()
}

/// RMS distance of the two true endpoints from the reconstructed line mapped by `h`.
fn line_error_3d(h: &Mat4, line: &[Vec4; 2], truth: &[Vector3<f64>; 2]) -> f64 {
    let (u, v) = (h * line[0], h * line[1]);
    let d: Vec<f64> = truth
        .iter()
        .map(|a| point_line_distance(a, &u, &v))
        .collect();
    ((d[0] * d[0] + d[1] * d[1]) / 2.0).sqrt()
}

/// Per reconstructed line, the RMS image distance (px) of its measured segment endpoints from
/// its reprojection, over all block views.
fn line_reprojection_px(data: &Data, rec: &Recon) -> Vec<f64> {
    rec.lines
        .iter()
        .map(|(q, line)| {
            let mut sq = 0.0;
            let mut count = 0;
            for (k, cam) in rec.cameras.iter().enumerate() {
                let p = data.transforms[k].unstandardize_camera(cam);
                let l = project_line(&p, line);
                let l = l / l.x.hypot(l.y);
                for e in data.segments[k][*q] {
                    sq += l.dot(&hom(&e)).powi(2);
                    count += 1;
                }
            }
            (sq / count as f64).sqrt()
        })
        .collect()
}

/// RMS image distance (px) of the point observations from the reprojected points.
fn point_reprojection_px(data: &Data, rec: &Recon, pixels: &[Vec<Vec2>]) -> f64 {
    let mut sq = 0.0;
    let mut count = 0;
    for (k, cam) in rec.cameras.iter().enumerate() {
        let p = data.transforms[k].unstandardize_camera(cam);
        for (x, obs) in rec.points.iter().zip(&pixels[k]) {
            let y = p * x;
            sq += (y.xy() / y.z - obs).norm_squared();
            count += 1;
        }
    }
    (sq / count as f64).sqrt()
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let k = v.len() / 2;
    if v.len() % 2 == 1 {
        v[k]
    } else {
        (v[k - 1] + v[k]) / 2.0
    }
}

/// Lines triangulated linearly from the true (standardized) cameras and the measured lines:
/// the two right singular vectors of the smallest singular values of the stacked back-projected
/// planes `lᵢᵀ Pᵢ` (the reference the factorization is compared with).
fn triangulate_lines(cameras: &[Mat34], lines: &[Vec<Vec3>]) -> Vec<[Vec4; 2]> {
    (0..lines[0].len())
        .map(|q| {
            let planes = DMatrix::from_fn(cameras.len(), 4, |i, c| {
                (lines[i][q].transpose() * cameras[i])[c]
            });
            let svd = planes.svd(false, true);
            let vt = svd.v_t.expect("requested");
            let mut order: Vec<usize> = (0..4).collect();
            order.sort_by(|&a, &b| svd.singular_values[a].total_cmp(&svd.singular_values[b]));
            let row = |k: usize| vt.row(order[k]).transpose().fixed_rows::<4>(0).into_owned();
            [row(0), row(1)]
        })
        .collect()
}

/// The protocol-C scene of a seed with its standardized data.
fn protocol_c(seed: u64, noise: mvg::synth::Noise) -> (mvg::synth::Scene, Data) {
    use mvg::synth::{arc, line_tracks, ArcParams, SynthOptions, ARC_IMAGE_SIDE};
    let scene = arc(
        &ArcParams::default(),
        &SynthOptions::seeded(seed).with_noise(noise),
    )
    .unwrap();
    let m = scene.views();
    let t = unit_box_for_size(ARC_IMAGE_SIDE, ARC_IMAGE_SIDE).unwrap();
    let lt = line_tracks(&scene);
    let views: Vec<usize> = (0..m).collect();
    let lines = lt.complete_lines(&views);
    let points: Vec<usize> = (0..scene.points.len()).collect();
    let data = Data::new(&scene.tracks, &points, &lt, &views, &lines, vec![t; m]).unwrap();
    (scene, data)
}

fn noise_free_protocol_c_reconstructs_every_line_exactly() {
    let (scene, data) = protocol_c(3, mvg::synth::Noise::None);
    let true_cams: Vec<Mat34> = scene
        .projective_cameras()
        .iter()
        .zip(&data.transforms)
        .map(|(p, t)| t.standardize_camera(p))
        .collect();
    let m = true_cams.len();
    for method in Method::ALL {
        // Estimated from noise-free points: exact up to rounding.
        let links = estimate_links(
            method,
            &scene.tracks,
            &(0..m).collect::<Vec<_>>(),
            &data.transforms,
            "8point",
        )
        .unwrap();
        for iterations in [0, 1] {
            let rec = reconstruct(&data, &links, false, iterations).unwrap();
            assert_eq!(rec.lines.len(), 50);
            let mut px = line_reprojection_px(&data, &rec);
            px.sort_by(f64::total_cmp);
            assert!(
                px[49] < 1e-6,
                "{} iter {iterations}: worst {:.1e} px",
                method.name(),
                px[49]
            );
            let h = align_projective(&rec.points, &scene.points).unwrap();
            for (q, line) in &rec.lines {
                let (a, b) = scene.lines[data.lines.lines[*q]];
                let e = line_error_3d(&h, line, &[a, b]);
                assert!(e < 1e-6, "{}: line {q} 3D error {e:.1e}", method.name());
            }
        }
    }
    // With the true tensors the transferred via-points are P_i Y to rounding (scales included):
    // the lines factorize exactly and the near-plane lines are flagged but still exact.
    let pairs = chain_links(m, ChainPolicy::Parallel { key: 0 }).unwrap();
    let links: Vec<DepthLink> = pairs
        .iter()
        .map(|&(i, j)| DepthLink {
            parent: i,
            child: j,
            f: mvg::tensor::fundamental_from_cameras(&true_cams[i], &true_cams[j]),
            epipole: mvg::tensor::epipole(&true_cams[i], &true_cams[j]),
        })
        .collect();
    let rec = reconstruct(&data, &Links::F(links), false, 0).unwrap();
    assert!(line_reprojection_px(&data, &rec).iter().all(|e| *e < 1e-6));
}

/// The house folder: `$MVG_DATA_DIR/house` or `<workspace>/../shared/data/house`; `None` (with
/// a message) when absent, except under `CI=true`, where absence fails the test.
fn house_dir() -> Option<PathBuf> {
    let base = match std::env::var_os("MVG_DATA_DIR") {
        Some(v) if !v.is_empty() => PathBuf::from(v),
        _ => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    };
    let dir = base.join("house");
    if dir.is_dir() {
        return Some(dir);
    }
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("dataset house not found (set MVG_DATA_DIR); data sets are required under CI");
    }
    eprintln!("skipping: dataset house not found (set MVG_DATA_DIR)");
    None
}

/// The house's largest complete line block with the point tracks complete in its views.
struct House {
    data: Data,
    pixels: Vec<Vec<Vec2>>,
    points: Vec<usize>,
    views: Vec<usize>,
    corners: Tracks,
    truth_cameras: Vec<Mat34>,
    truth_points: Vec<Vector3<f64>>,
    truth_lines: Vec<[Vector3<f64>; 2]>,
}

fn house(dir: &std::path::Path, views: Option<Vec<usize>>) -> House {
    let corners = mvg::io::read_vgg(dir).unwrap();
    let lt = mvg::io::read_vgg_lines(dir).unwrap();
    assert_eq!((lt.views(), lt.lines(), lt.observations()), (10, 30, 223));
    let (views, lines) = match views {
        Some(v) => {
            let l = lt.complete_lines(&v);
            (v, l)
        }
        None => {
            let b = lt.largest_complete_block(3).unwrap();
            (b.views.collect(), b.lines)
        }
    };
    let points: Vec<usize> = (0..corners.tracks())
        .filter(|&p| views.iter().all(|&v| corners.get(v, p).is_some()))
        .collect();
    let t = unit_box_for_size(768.0, 576.0).unwrap();
    let data = Data::new(&corners, &points, &lt, &views, &lines, vec![t; views.len()]).unwrap();
    let pixels = views
        .iter()
        .map(|&v| points.iter().filter_map(|&p| corners.get(v, p)).collect())
        .collect();
    House {
        data,
        pixels,
        points,
        views,
        corners,
        truth_cameras: mvg::io::read_vgg_cameras(dir).unwrap(),
        truth_points: mvg::io::read_points3d(&dir.join("house.p3d")).unwrap(),
        truth_lines: mvg::io::read_lines3d(&dir.join("house.l3d")).unwrap(),
    }
}

/// Median line reprojection (px), median 3D line error (% of the point cloud's size, after
/// projective alignment on the points) and point RMS reprojection (px) of one house run.
fn house_figures(h: &House, rec: &Recon) -> (f64, f64, f64) {
    let mut px = line_reprojection_px(&h.data, rec);
    let truth: Vec<Vector3<f64>> = h.points.iter().map(|&p| h.truth_points[p]).collect();
    let size = mvg::metrics::scene_size(&truth);
    let a = align_projective(&rec.points, &truth).unwrap();
    let mut e3: Vec<f64> = rec
        .lines
        .iter()
        .map(|(q, line)| {
            100.0 * line_error_3d(&a, line, &h.truth_lines[h.data.lines.lines[*q]]) / size
        })
        .collect();
    (
        median(&mut px),
        median(&mut e3),
        point_reprojection_px(&h.data, rec, &h.pixels),
    )
}

fn house_lines_reproject_onto_their_segments() {
    let Some(dir) = house_dir() else { return };
    let h = house(&dir, None);
    assert_eq!(h.views, vec![0, 1, 2, 3, 4]);
    assert_eq!(h.data.lines.lines.len(), 26);
    let links = estimate_links(
        Method::FParallel,
        &h.corners,
        &h.views,
        &h.data.transforms,
        "8point",
    )
    .unwrap();
    let rec = reconstruct(&h.data, &links, false, 1).unwrap();
    let (px, e3, pt) = house_figures(&h, &rec);
    // Measured (the ignored house table): 0.23 px median line reprojection, 0.55 px point
    // RMS, 0.31 % median 3D line error after alignment. The bounds are loose on purpose: a
    // wrong sign or scale anywhere gives errors of tens of pixels.
    assert!(px < 1.0 && pt < 1.0 && e3 < 5.0, "{px} px, {e3} %, {pt} px");
}

fn protocol_c_table() {
    let trials = 50u64;
    println!("protocol C: cube [-1,1]^3, 10 views on a 90° arc of radius 2, 50 points + 50 lines, ±1 px uniform, {trials} trials");
    println!("3D line error = RMS distance of the true endpoints to the aligned line (world units; cube side 2)");
    println!(
        "{:<18} {:>4} | {:>10} {:>10} | {:>10} {:>10} | {:>8}",
        "method", "iter", "3D all", "px all", "3D kept", "px kept", "flagged"
    );
    let noise = mvg::synth::Noise::Uniform { half_width: 1.0 };
    let mut bins: Vec<Vec<f64>> = vec![Vec::new(); 4];
    for method in Method::ALL {
        for iterations in [0, 1] {
            let mut all3 = Vec::new();
            let mut allpx = Vec::new();
            let mut kept3 = Vec::new();
            let mut keptpx = Vec::new();
            let mut flagged = 0usize;
            for seed in 0..trials {
                let (scene, data) = protocol_c(seed, noise);
                let m = scene.views();
                let views: Vec<usize> = (0..m).collect();
                let links =
                    estimate_links(method, &scene.tracks, &views, &data.transforms, "8point")
                        .unwrap();
                for drop in [false, true] {
                    let rec = reconstruct(&data, &links, drop, iterations).unwrap();
                    let h = align_projective(&rec.points, &scene.points).unwrap();
                    let px = line_reprojection_px(&data, &rec);
                    for ((q, line), p) in rec.lines.iter().zip(px) {
                        let (a, b) = scene.lines[data.lines.lines[*q]];
                        let e = line_error_3d(&h, line, &[a, b]);
                        if drop {
                            kept3.push(e);
                            keptpx.push(p);
                        } else {
                            all3.push(e);
                            allpx.push(p);
                            if method == Method::FParallel && iterations == 0 {
                                let s = rec.conditioning[*q].sine;
                                let bin = if s < 1e-3 {
                                    0
                                } else if s < 1e-2 {
                                    1
                                } else if s < 1e-1 {
                                    2
                                } else {
                                    3
                                };
                                bins[bin].push(e);
                            }
                        }
                    }
                    if !drop {
                        flagged += rec
                            .conditioning
                            .iter()
                            .filter(|c| c.near_epipolar_plane)
                            .count();
                    }
                }
            }
            println!(
                "{:<18} {:>4} | {:>10.4} {:>10.3} | {:>10.4} {:>10.3} | {:>8.2}",
                method.name(),
                iterations,
                median(&mut all3),
                median(&mut allpx),
                median(&mut kept3),
                median(&mut keptpx),
                flagged as f64 / trials as f64
            );
        }
    }
    // Reference: lines triangulated linearly from the true cameras.
    let mut reference = Vec::new();
    let mut truth_px = Vec::new();
    for seed in 0..trials {
        let (scene, data) = protocol_c(seed, noise);
        let cams: Vec<Mat34> = scene
            .projective_cameras()
            .iter()
            .zip(&data.transforms)
            .map(|(p, t)| t.standardize_camera(p))
            .collect();
        for (q, line) in triangulate_lines(&cams, &data.lines.image_lines)
            .iter()
            .enumerate()
        {
            let (a, b) = scene.lines[data.lines.lines[q]];
            reference.push(line_error_3d(&Mat4::identity(), line, &[a, b]));
        }
        let truth = Recon {
            cameras: cams,
            points: Vec::new(),
            lines: data
                .lines
                .lines
                .iter()
                .enumerate()
                .map(|(q, &l)| (q, [scene.lines[l].0.push(1.0), scene.lines[l].1.push(1.0)]))
                .collect(),
            conditioning: Vec::new(),
        };
        truth_px.extend(line_reprojection_px(&data, &truth));
    }
    println!(
        "reference (linear triangulation from the true cameras): median 3D {:.4}; true lines: median {:.3} px",
        median(&mut reference),
        median(&mut truth_px)
    );
    println!("parallel F, no iteration: median 3D error by the line's worst sine |l·e|/(‖l‖‖e‖)");
    for (name, b) in ["< 1e-3", "1e-3..1e-2", "1e-2..1e-1", ">= 1e-1"]
        .iter()
        .zip(bins.iter_mut())
    {
        println!("  {name:<11} {:>5} lines  median {:.4}", b.len(), median(b));
    }
}

fn house_table() {
    let Some(dir) = house_dir() else { return };
    for views in [None, Some((0..10).collect::<Vec<usize>>())] {
        let h = house(&dir, views);
        println!(
            "house: views {:?}, {} complete lines, {} complete points",
            h.views,
            h.data.lines.lines.len(),
            h.points.len()
        );
        // Ground truth's own figures.
        let mut gt_px = Vec::new();
        for (q, &l) in h.data.lines.lines.iter().enumerate() {
            let [a, b] = h.truth_lines[l];
            let line = [Vec4::new(a.x, a.y, a.z, 1.0), Vec4::new(b.x, b.y, b.z, 1.0)];
            let mut sq = 0.0;
            for (k, &v) in h.views.iter().enumerate() {
                let il = project_line(&h.truth_cameras[v], &line);
                let il = il / il.x.hypot(il.y);
                for e in h.data.segments[k][q] {
                    sq += il.dot(&hom(&e)).powi(2);
                }
            }
            gt_px.push((sq / (2 * h.views.len()) as f64).sqrt());
        }
        println!(
            "  ground truth (P, l3d): median line reprojection {:.3} px",
            median(&mut gt_px)
        );
        println!(
            "  {:<18} {:>8} {:>4} | {:>9} {:>9} {:>9} | {:>7}",
            "method", "F", "iter", "line px", "3D %", "point px", "flagged"
        );
        for method in Method::ALL {
            if h.views.len() == 10 && matches!(method, Method::FParallel | Method::TParallel) {
                // Views 0 and 9 share only 7 corners: no parallel chain from view 0.
                continue;
            }
            for f_method in ["8point", "optimal"] {
                if matches!(method, Method::TParallel | Method::TSerial) && f_method == "optimal" {
                    continue;
                }
                let links = match estimate_links(
                    method,
                    &h.corners,
                    &h.views,
                    &h.data.transforms,
                    f_method,
                ) {
                    Ok(l) => l,
                    Err(e) => {
                        println!("  {:<18} {f_method:>8}: {e}", method.name());
                        continue;
                    }
                };
                for iterations in [0, 1, 5] {
                    match reconstruct(&h.data, &links, false, iterations) {
                        Ok(rec) => {
                            let (px, e3, pt) = house_figures(&h, &rec);
                            let flagged = rec
                                .conditioning
                                .iter()
                                .filter(|c| c.near_epipolar_plane)
                                .count();
                            let tname = if matches!(method, Method::TParallel | Method::TSerial) {
                                "alg."
                            } else {
                                f_method
                            };
                            println!(
                                "  {:<18} {:>8} {:>4} | {:>9.3} {:>9.3} {:>9.3} | {:>7}",
                                method.name(),
                                tname,
                                iterations,
                                px,
                                e3,
                                pt,
                                flagged
                            );
                        }
                        Err(e) => {
                            println!("  {:<18} {f_method:>8} {iterations:>4}: {e}", method.name())
                        }
                    }
                }
            }
        }
    }
}

fn main() {
    noise_free_protocol_c_reconstructs_every_line_exactly();
    house_lines_reproject_onto_their_segments();
    protocol_c_table();
    house_table();
}
