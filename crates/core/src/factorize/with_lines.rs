//! Joint projective factorization of complete point tracks and complete line tracks
//! (Triggs, CVPR'96 §3–4).
//!
//! Points: depths chained through the views from fundamental matrices and epipoles, exactly as
//! in [`super::factorize`]. Lines: each image segment gives its line `l_ip`; two via-points
//! are taken on the root image's line (the feet of the segment ends), transferred along the
//! same links with consistent scales (`y_j = −(l_j × F y_i) / (l_j · e)`,
//! [`super::lines::transfer_lines`]), so the via-point columns join the point columns in one
//! `3m × (n + 2L)` matrix, which is balanced (points and line pairs alike), each line's two
//! columns orthonormalized, and factorized at rank 4. Iterations re-read the point depths
//! from the factorization and move each reprojected via-point onto its measured line.
//!
//! Lines nearly in an epipolar plane of a link (`|l · e|` small) cannot be transferred
//! reliably; they are kept but reported in [`LineFactorization::flagged`], with the reason.
//!
//! The iterations are guarded against the false solutions of the Sturm–Triggs iteration
//! (Oliensis–Hartley) as the point path is ([`DegeneracyGuard`]): an iterate whose re-read
//! point depths leave a view or a point with almost none of the mean depth, or flip the sign
//! of too many of them, is refused; the previous factorization is kept and the stop reported
//! in [`LineFactorization::warnings`].

use super::depths::DepthLink;
use super::iterate::{depth_flags, measurement_matrix, split_factors, DegeneracyGuard};
use super::joint::recover_depths;
use super::lines::{
    corrected_via_points, join_points_and_lines, lines_from_structure, project_line,
    transfer_lines, via_points_on_line, LineConditioning, LineCorrection, LineTransferOptions,
};
use super::observations::{depth_shares, track_shape, Observations};
use super::pairs::PairEstimation;
use super::projective::{DepthStart, FactorizeOptions};
use super::rank4::{rank4_factorize, Rank4};
use crate::error::{MvgError, Result};
use crate::geom::{hom, Mat34, Vec2, Vec3, Vec4};
use crate::io::lines::line_through;
use crate::standardize::{standardize_views, Standardization, StandardizedViews};

/// A joint point and line reconstruction (pixels, projective frame).
#[derive(Debug, Clone)]
pub struct LineFactorization {
    /// Cameras `P_i` (pixels), unit Frobenius norm.
    pub cameras: Vec<Mat34>,
    /// Points `X_p`, unit norm.
    pub points: Vec<Vec4>,
    /// Lines, each as two homogeneous points spanning it.
    pub lines: Vec<[Vec4; 2]>,
    /// The lines transferred through a near-epipolar plane, with the worst transfer of each
    /// ([`LineConditioning::reason`] says why in words).
    pub flagged: Vec<(usize, LineConditioning)>,
    /// Mean distance between each measured point and its reprojection (px).
    pub point_error_px: f64,
    /// Mean distance of the measured segment ends from the reprojected lines (px).
    pub line_error_px: f64,
    /// The view pairs `(parent, child)` of the chain.
    pub links: Vec<(usize, usize)>,
    /// Factorizations kept: 1 + the iterations run before the end or a guard's stop.
    pub factorizations: usize,
    /// Why the iterations stopped early, if they did (the false-solution guard).
    pub warnings: Vec<String>,
}

impl LineFactorization {
    /// `(line, why)` for each flagged line, in words; with `views`, view `k` of the input of
    /// [`factorize_with_lines`] is named `views[k]` (for instance the input's view numbers
    /// of a block of views).
    ///
    /// Panics if a view is out of range of `views`.
    pub fn flagged_reasons(&self, views: Option<&[usize]>) -> Vec<(usize, String)> {
        self.flagged
            .iter()
            .filter_map(|(l, c)| {
                let c = views.map_or(*c, |v| c.renumbered(v));
                c.reason().map(|why| (*l, why))
            })
            .collect()
    }
}

/// Factorize complete point tracks `points[i][p]` and complete line tracks
/// `segments[i][l]` (two pixel end points of line `l` in view `i`) jointly.
///
/// Uses from `opts`: the standardization (Hartley or none; the unit box is applied as Hartley
/// here), the chain policy, the pair estimator, the rank-4 method and the iterations; the
/// depth start must be the chain and the balancing is always the joint one.
///
/// Errors: shapes that do not match, fewer than 8 points, a segment with coinciding ends or
/// non-finite values (invalid input); the errors of the depth recovery and of the
/// factorization (degenerate).
pub fn factorize_with_lines(
    points: &[Vec<Vec2>],
    segments: &[Vec<[Vec2; 2]>],
    opts: &FactorizeOptions,
) -> Result<LineFactorization> {
    let (m, n) = track_shape(points, 2, 8, "factorization with lines")?;
    if segments.len() != m {
        return Err(MvgError::argument(
            "segments",
            format!(
                "expected one list of segments per view ({m} views), got {}",
                segments.len()
            ),
        ));
    }
    let (_, nl) = track_shape(segments, m, 0, "factorization with lines")?;
    if opts.start != DepthStart::Chain {
        return Err(MvgError::argument(
            "start",
            "lines are transferred along the F chain: use the chain start",
        ));
    }
    let scheme = match opts.standardization {
        Standardization::None => Standardization::None,
        _ => Standardization::Hartley,
    };
    let StandardizedViews { x: xs, transforms } = standardize_views(points, scheme)?;
    // Standardized image lines and the ends of each segment.
    let mut image_lines = vec![Vec::with_capacity(nl); m];
    let mut ends = vec![Vec::with_capacity(nl); m];
    for (i, view) in segments.iter().enumerate() {
        for (l, seg) in view.iter().enumerate() {
            let finite = seg.iter().all(|p| p.x.is_finite() && p.y.is_finite());
            let line = line_through(seg).filter(|_| finite).ok_or_else(|| {
                MvgError::argument(
                    "segments",
                    format!("segment of line {l} in view {i} has coinciding or non-finite ends"),
                )
            })?;
            image_lines[i].push(transforms[i].apply_line(&line));
            ends[i].push(seg.map(|p| transforms[i].apply(&hom(&p))));
        }
    }
    let est = PairEstimation::new(opts.pair, opts.sigma_px, opts.seed);
    let depth_opts = opts.depth_options();
    let rec = recover_depths(points, &transforms, &depth_opts, &est)?;
    let root = rec.plan.root;
    let links: &[DepthLink] = &rec.plan.links;
    let via: Vec<[Vec3; 2]> = image_lines[root]
        .iter()
        .zip(&ends[root])
        .map(|(l, [a, b])| via_points_on_line(l, a, b))
        .collect();
    let transfer = transfer_lines(
        &image_lines,
        &via,
        root,
        links,
        &LineTransferOptions::default(),
    );
    let flagged = transfer
        .flagged()
        .into_iter()
        .map(|l| (l, transfer.conditioning[l]))
        .collect();
    let obs = Observations::new(&xs, None);
    let mut depths = rec.chain.depths.clone();
    let mut wl = transfer.via_points;
    let mut factorizations = 0;
    let mut warnings = Vec::new();
    let guard = DegeneracyGuard::default();
    // The last kept factorization; `depths` are its re-read point depths.
    let mut kept: Option<Rank4> = None;
    let f = loop {
        let wp = measurement_matrix(&xs, &depths);
        let joint = join_points_and_lines(wp.as_ref(), wl.as_ref(), Some(&opts.balance))?;
        let f = rank4_factorize(joint.w.as_ref(), opts.rank4)?;
        // λ'_ip = x_ipᵀ (P_i X_p) / ‖x_ip‖², with the sign changes against the last depths.
        let (cams, pts) = split_factors(&f, n);
        let re = obs.reproject(&cams, &pts, Some(&depths));
        if let Some(previous) = kept.take() {
            let (views, points) = depth_shares(&re.depths);
            let flags = depth_flags(views, points, Some(re.sign_changes), m * n, &guard);
            if !flags.is_empty() {
                warnings.push(format!(
                    "stopped at iteration {}: {} — the depths are drifting to a false solution; the previous factorization is kept",
                    factorizations,
                    flags.join("; ")
                ));
                break previous;
            }
        }
        factorizations += 1;
        if factorizations > opts.iterations {
            break f;
        }
        wl = corrected_via_points(
            f.p.as_ref(),
            f.x.subcols(n, 2 * nl),
            &image_lines,
            LineCorrection::Homogeneous,
        );
        depths = re.depths;
        kept = Some(f);
    };
    let (cams_std, pts) = split_factors(&f, n);
    let cameras: Vec<Mat34> = cams_std
        .iter()
        .zip(&transforms)
        .map(|(p, t)| {
            let q = t.unstandardize_camera(p);
            q / q.norm()
        })
        .collect();
    let pts: Vec<Vec4> = pts.iter().map(|v| v / v.norm()).collect();
    let lines = lines_from_structure(f.x.as_ref(), n, nl);
    let point_error_px = Observations::new(&xs, Some(&transforms))
        .reproject(&cams_std, &pts, None)
        .error
        .mean;
    let mut lerr = 0.0;
    for (p, view) in cameras.iter().zip(segments) {
        for (line, ends) in lines.iter().zip(view) {
            let img = project_line(p, line);
            let s = img.xy().norm();
            lerr += ends.iter().map(|e| img.dot(&hom(e)).abs() / s).sum::<f64>();
        }
    }
    Ok(LineFactorization {
        cameras,
        points: pts,
        lines,
        flagged,
        point_error_px,
        line_error_px: if nl > 0 {
            lerr / (2 * m * nl) as f64
        } else {
            0.0
        },
        links: links.iter().map(|l| (l.parent, l.child)).collect(),
        factorizations,
        warnings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::{ml_residual_floor, projective_dof, projective_measurements};
    use crate::synth::{arc, line_tracks, ArcParams, Noise, SynthOptions};
    use crate::testing::{assert_count_failing, assert_per_trial};
    use nalgebra::DMatrix;

    fn scene(noise: f64, seed: u64) -> (Vec<Vec<Vec2>>, Vec<Vec<[Vec2; 2]>>) {
        let s = arc(
            &ArcParams::default(),
            &SynthOptions::seeded(seed).with_noise(if noise > 0.0 {
                Noise::Uniform { half_width: noise }
            } else {
                Noise::None
            }),
        )
        .unwrap();
        let lt = line_tracks(&s);
        let m = s.views();
        let pts = (0..m)
            .map(|i| {
                (0..s.tracks.tracks())
                    .map(|p| s.tracks.get(i, p).unwrap())
                    .collect()
            })
            .collect();
        let segs = (0..m)
            .map(|i| (0..lt.lines()).map(|l| lt.segment(i, l).unwrap()).collect())
            .collect();
        (pts, segs)
    }

    #[test]
    fn noise_free_points_and_lines_are_reconstructed_exactly() {
        // Seeds 0..50 of protocol C without noise, serial and parallel chains: per trial the
        // worst mean point and line error (px) must be at rounding level (no ML floor applies).
        let (mut points, mut lines) = (vec![], vec![]);
        for seed in 0..50 {
            let (pts, segs) = scene(0.0, seed);
            let (mut pe, mut le) = (0.0f64, 0.0f64);
            for chain in [
                super::super::ChainPolicy::Serial,
                super::super::ChainPolicy::Parallel { key: 0 },
            ] {
                let opts = FactorizeOptions {
                    chain,
                    ..FactorizeOptions::default()
                };
                let f = factorize_with_lines(&pts, &segs, &opts).unwrap();
                assert_eq!(f.lines.len(), segs[0].len());
                pe = pe.max(f.point_error_px);
                le = le.max(f.line_error_px);
            }
            points.push(pe);
            lines.push(le);
        }
        // Measured maxima over the 50 trials: 7.7e-12 px and 5.7e-12 px; none above the bounds,
        // one allowed for margin.
        assert_per_trial(&points, 1e-6, 1, "noise-free mean point error (px)");
        assert_per_trial(&lines, 1e-6, 1, "noise-free mean line error (px)");
    }

    #[test]
    fn noisy_lines_reproject_near_the_noise_and_iterations_help() {
        // Seeds 0..50 of protocol C with ±1 px uniform noise on points and segment ends
        // (σ = 1/√3 px per coordinate). Per trial: the iterated mean point error within
        // `K_POINTS` times the mean distance of an ML reconstruction of the points alone (its
        // per-coordinate floor times √(π/2); one iteration of the algebraic factorization
        // stays well above it, median 1.32), the one-shot mean line error within `K_LINES`
        // times the mean absolute noise across a line (σ √(2/π); the transferred lines are
        // far from ML, median 2.1, 0.9 quantile 3.2). Measured: no trial above the point bound
        // (maximum 1.92), one above the line bound (8.1), no warning, the iterated lines worse
        // on 3 trials; allowed: one more of each.
        const K_POINTS: f64 = 2.0;
        const K_LINES: f64 = 4.0;
        let sigma = 1.0 / 3f64.sqrt();
        let (mut points, mut lines) = (vec![], vec![]);
        let (mut no_worse, mut quiet) = (vec![], vec![]);
        for seed in 0..50 {
            let (pts, segs) = scene(1.0, seed);
            let (m, n) = (pts.len(), pts[0].len());
            let point_floor = (std::f64::consts::FRAC_PI_2).sqrt()
                * ml_residual_floor(sigma, projective_dof(m, n), projective_measurements(m * n));
            let line_floor = sigma * (2.0 / std::f64::consts::PI).sqrt();
            let one = factorize_with_lines(&pts, &segs, &FactorizeOptions::default()).unwrap();
            let it = factorize_with_lines(
                &pts,
                &segs,
                &FactorizeOptions {
                    iterations: 1,
                    ..FactorizeOptions::default()
                },
            )
            .unwrap();
            assert_eq!(it.factorizations, 2);
            points.push(it.point_error_px / point_floor);
            lines.push(one.line_error_px / line_floor);
            no_worse.push(it.line_error_px <= one.line_error_px);
            quiet.push(it.warnings.is_empty());
        }
        assert_per_trial(&points, K_POINTS, 1, "iterated mean point error / ML floor");
        assert_per_trial(&lines, K_LINES, 2, "one-shot mean line error / noise floor");
        assert_count_failing(&quiet, 1, "iterated without warnings");
        // Nothing selects the iterate on the line error: it improves on most trials only.
        assert_count_failing(&no_worse, 4, "iterated lines no worse");
    }

    #[test]
    fn false_solutions_are_flagged() {
        let g = DegeneracyGuard::default();
        let flags = |d: &DMatrix<f64>, changed| {
            let (views, points) = depth_shares(&crate::linalg::to_faer(d));
            depth_flags(views, points, Some(changed), d.len(), &g)
        };
        let healthy = DMatrix::from_fn(4, 20, |i, p| 1.0 + 0.1 * ((i * 7 + p) % 5) as f64);
        assert!(flags(&healthy, 0).is_empty());
        // A view whose depths collapse to zero.
        let mut collapsed = healthy.clone();
        collapsed.row_mut(2).iter_mut().for_each(|v| *v *= 1e-6);
        let f = flags(&collapsed, 0);
        assert!(f.len() == 1 && f[0].contains("view 2"), "{f:?}");
        // A point whose depths collapse (4 changes of sign, to zero) and 3 more sign changes.
        let mut flipped = healthy.clone();
        flipped.column_mut(7).iter_mut().for_each(|v| *v = 0.0);
        let f = flags(&flipped, 7);
        assert!(f.iter().any(|s| s.contains("point 7")), "{f:?}");
        assert!(
            f.iter().any(|s| s.contains("7 of 80 depths changed sign")),
            "{f:?}"
        );
    }

    #[test]
    fn bad_segments_are_refused() {
        let (mut short, mut coinciding) = (vec![], vec![]);
        for seed in 0..50 {
            let (pts, mut segs) = scene(0.5, seed);
            short.push(
                factorize_with_lines(&pts, &segs[..3], &FactorizeOptions::default()).is_err(),
            );
            segs[2][4] = [Vec2::new(1.0, 1.0), Vec2::new(1.0, 1.0)];
            coinciding.push(
                factorize_with_lines(&pts, &segs, &FactorizeOptions::default())
                    .is_err_and(|e| e.to_string().contains("line 4 in view 2")),
            );
        }
        assert_count_failing(&short, 0, "one list of segments per view");
        assert_count_failing(&coinciding, 0, "coinciding segment ends named");
    }
}
