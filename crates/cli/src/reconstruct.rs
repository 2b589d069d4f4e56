//! `mvg reconstruct INPUT [--format F] [--frame projective|metric] [--output OUT.json] …`.
//!
//! The projective frame is reconstructed by projective factorization (Sturm–Triggs) of the
//! complete tracks; with `--lines`, the line tracks seen in every used view join the points
//! in one factorization (Triggs, CVPR'96). `--views` restricts the reconstruction to some of
//! the views (the others get no camera).

use crate::Failure;
use mvg::factorize::{
    factorize_tracks, factorize_with_lines, FactorizeNames, FactorizeOptions, LineFactorization,
};
use mvg::geom::Vec2;
use mvg::io::{read_tracks, read_vgg_lines, write_reconstruction, LineTracks, TrackFormat};
use mvg::metrics::reprojection_stats;
use mvg::{Frame, Reconstruction, Tracks, ViewCamera};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Arguments of `mvg reconstruct`.
#[derive(clap::Args)]
pub struct Args {
    /// The track file or folder.
    input: PathBuf,
    /// Track file format: vgg, viff, matrix, csv or auto.
    #[arg(long, default_value = "auto")]
    format: String,
    /// The frame of the result. Only `projective` is available so far (the metric upgrade
    /// needs autocalibration).
    #[arg(long, default_value = "metric", value_parser = ["projective", "metric"])]
    frame: String,
    /// Write the reconstruction file (JSON) here; nothing is written on failure.
    #[arg(long)]
    output: Option<PathBuf>,
    /// Seed of the robust pair estimator.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print only errors.
    #[arg(long)]
    quiet: bool,
    /// Use only the tracks (and with --lines, the line tracks) seen in every used view; the
    /// others are left out of the result. Without it, an incomplete track is an error.
    #[arg(long)]
    complete_only: bool,
    /// Reconstruct from these views only, e.g. `0-4` or `0,2,5-7` (0-based, at least two);
    /// the other views get no camera. Default: every view.
    #[arg(long)]
    views: Option<String>,
    /// Line matches to factorize jointly with the points (Triggs, CVPR'96): a VGG folder
    /// holding `*nview-lines` and the per-view `*.lines` files, or the `*nview-lines` file.
    /// Its views are the views of INPUT. The result gets a `lines` entry per reconstructed
    /// line (two homogeneous points spanning it).
    #[arg(long)]
    lines: Option<PathBuf>,
    /// Per-image standardization: hartley, unit_box or none (names checked by the library).
    #[arg(long, default_value = "hartley")]
    standardization: String,
    /// How the views are chained for depth recovery: serial, parallel or tree.
    #[arg(long, default_value = "serial")]
    chain: String,
    /// The key view of the parallel chain (a view number of the input, among --views).
    #[arg(long, default_value_t = 0)]
    key: usize,
    /// Re-solve the depths jointly from all candidate view pairs (scale-consistent links).
    #[arg(long)]
    joint: bool,
    /// Estimator of each chained fundamental matrix: 8point, optimal or robust.
    #[arg(long, default_value = "8point")]
    pair_method: String,
    /// Image noise σ in px, for the optimal and robust pair estimators.
    #[arg(long, default_value_t = 1.0)]
    sigma: f64,
    /// Depth start: chain (from the F's) or affine (λ = 1, needs --iterations).
    #[arg(long, default_value = "chain")]
    start: String,
    /// Balancing before each factorization: measurement, depths or none.
    #[arg(long, default_value = "measurement")]
    balancing: String,
    /// Rank-4 factorization method: auto, svd or subspace.
    #[arg(long, default_value = "auto")]
    rank4: String,
    /// Depth re-estimation iterations after the first factorization.
    #[arg(long, default_value_t = 0)]
    iterations: usize,
}

/// Parse a view list such as `0-4` or `0,2,5-7` for `views` views: distinct, in range, at
/// least two, in the order given.
fn parse_views(text: &str, views: usize) -> Result<Vec<usize>, Failure> {
    let bad = |why: String| Failure::usage(format!("--views {text:?}: {why}"));
    let mut out = Vec::new();
    for part in text.split(',').map(str::trim) {
        let number = |t: &str| {
            t.trim()
                .parse::<usize>()
                .map_err(|_| bad(format!("{t:?} is not a view number (0-based)")))
        };
        let (a, b) = match part.split_once('-') {
            Some((a, b)) => (number(a)?, number(b)?),
            None => {
                let v = number(part)?;
                (v, v)
            }
        };
        if a > b {
            return Err(bad(format!("the range {part:?} is empty")));
        }
        for v in a..=b {
            if v >= views {
                return Err(bad(format!(
                    "view {v} out of range: the tracks have {views} views (0 to {})",
                    views.saturating_sub(1)
                )));
            }
            if out.contains(&v) {
                return Err(bad(format!("view {v} is listed twice")));
            }
            out.push(v);
        }
    }
    if out.len() < 2 {
        return Err(bad("a reconstruction needs at least two views".into()));
    }
    Ok(out)
}

/// The tracks of `views`, in that order, keeping only the tracks seen in all of them when
/// `complete_only`; with their original track numbers.
fn tracks_in_views(t: &Tracks, views: &[usize], complete_only: bool) -> (Tracks, Vec<usize>) {
    let keep: Vec<usize> = (0..t.tracks())
        .filter(|&j| !complete_only || views.iter().all(|&i| t.get(i, j).is_some()))
        .collect();
    let mut out = Tracks::new(views.len(), keep.len());
    for (k, &j) in keep.iter().enumerate() {
        for (a, &i) in views.iter().enumerate() {
            if let Some(p) = t.get(i, j) {
                out.set(a, k, p);
            }
        }
    }
    (out, keep)
}

/// Read the line matches for tracks of `views` views; exit 2 when the file is unusable or
/// its views do not match.
fn read_lines_for(path: &Path, views: usize) -> Result<LineTracks, Failure> {
    let lines = read_vgg_lines(path)?;
    if lines.views() != views {
        return Err(Failure::usage(format!(
            "{}: the line matches have {} views, the tracks {views}: they must describe the same images",
            path.display(),
            lines.views()
        )));
    }
    Ok(lines)
}

/// Joint point and line factorization of the complete block: `work` holds the points of the
/// used views (all complete), `lines` the line tracks to use (complete in those views).
fn factorize_block(
    work: &Tracks,
    views: &[usize],
    tracks: &LineTracks,
    lines: &[usize],
    opts: &FactorizeOptions,
) -> mvg::Result<LineFactorization> {
    let points = work.complete_views()?;
    let segments: Vec<Vec<[Vec2; 2]>> = views
        .iter()
        .map(|&i| lines.iter().filter_map(|&l| tracks.segment(i, l)).collect())
        .collect();
    factorize_with_lines(&points, &segments, opts)
}

/// What one factorization gives the output: the cameras of the used views, the points of the
/// kept tracks, the lines of the kept line tracks (in block order), and its own statistics.
struct Solved {
    cameras: Vec<mvg::geom::Mat34>,
    points: Vec<mvg::geom::Vec4>,
    lines: Vec<[mvg::geom::Vec4; 2]>,
    stats: BTreeMap<String, serde_json::Value>,
    summary: Vec<String>,
}

/// Reconstruct, print a summary, and with `--output` write the reconstruction file.
pub fn run(a: Args) -> Result<(), Failure> {
    if a.frame == "metric" {
        return Err(Failure::usage(
            "--frame metric: the metric upgrade (autocalibration) is not available yet; use --frame projective",
        ));
    }
    let format: TrackFormat = a.format.parse()?;
    let (tracks, used) = read_tracks(&a.input, format)?;
    let views = match &a.views {
        Some(text) => parse_views(text, tracks.views())?,
        None => (0..tracks.views()).collect(),
    };
    if a.lines.is_some() && !a.balancing.eq_ignore_ascii_case("measurement") {
        return Err(Failure::usage(
            "--balancing: with --lines the balancing is the joint one of points and line pairs; leave --balancing at its default",
        ));
    }
    let line_tracks = match &a.lines {
        Some(path) => Some(read_lines_for(path, tracks.views())?),
        None => None,
    };
    let in_views = if views.len() == tracks.views() {
        String::new()
    } else {
        format!(" of views {}", a.views.as_deref().unwrap_or_default())
    };
    let (work, kept) = tracks_in_views(&tracks, &views, a.complete_only);
    if !a.complete_only && !work.is_complete() {
        let (_, complete) = tracks_in_views(&tracks, &views, true);
        return Err(Failure {
            code: 3,
            message: format!(
                "{}: {} of {} tracks are not seen in every view{in_views}; projective factorization needs complete tracks: pass --complete-only to use the {} complete ones",
                a.input.display(),
                tracks.tracks() - complete.len(),
                tracks.tracks(),
                complete.len()
            ),
        });
    }
    let kept_lines = match (&line_tracks, &a.lines) {
        (Some(lt), Some(path)) => {
            let complete = lt.complete_lines(&views);
            if complete.is_empty() || (!a.complete_only && complete.len() < lt.lines()) {
                let hint = if complete.is_empty() {
                    "choose views that share some lines with --views".to_string()
                } else {
                    format!(
                        "pass --complete-only to use the {} complete ones",
                        complete.len()
                    )
                };
                return Err(Failure {
                    code: 3,
                    message: format!(
                        "{}: {} of {} line tracks are not seen in every view{in_views}; the joint factorization needs complete line tracks: {hint}",
                        path.display(),
                        lt.lines() - complete.len(),
                        lt.lines(),
                    ),
                });
            }
            complete
        }
        _ => Vec::new(),
    };
    let mut opts = FactorizeOptions {
        joint: a.joint,
        sigma_px: a.sigma,
        seed: a.seed,
        iterations: a.iterations,
        ..FactorizeOptions::default()
    };
    // The key view is named in the input's numbering; the factorization counts the used views.
    let key = if a.chain.eq_ignore_ascii_case("parallel") {
        views.iter().position(|&v| v == a.key).ok_or_else(|| {
            Failure::usage(format!(
                "--key {}: the key view of the parallel chain must be one of the used views",
                a.key
            ))
        })?
    } else {
        0
    };
    FactorizeNames {
        standardization: &a.standardization,
        chain: &a.chain,
        key,
        start: &a.start,
        balancing: &a.balancing,
        rank4: &a.rank4,
        pair: &a.pair_method,
    }
    .resolve(&mut opts)?;
    let solved = match &line_tracks {
        Some(lt) => solve_with_lines(&work, &views, lt, &kept_lines, &opts),
        None => solve_points(&work, &opts),
    }
    .map_err(|mut f| {
        // The library numbers the views it was given; say so when they are a selection.
        if views.len() < tracks.views() {
            f.message.push_str(&format!(
                " (views are numbered in the order of --views: view k is input view views[k] of {views:?})"
            ));
        }
        f
    })?;

    // Back to the input's numbering: views, tracks and lines left out are unreconstructed.
    let mut cameras = vec![None; tracks.views()];
    for (&i, p) in views.iter().zip(&solved.cameras) {
        cameras[i] = Some(ViewCamera::projective(*p));
    }
    let mut points = vec![None; tracks.tracks()];
    for (&j, x) in kept.iter().zip(&solved.points) {
        points[j] = Some(*x);
    }
    let mut lines = vec![None; line_tracks.as_ref().map_or(0, LineTracks::lines)];
    for (&l, x) in kept_lines.iter().zip(&solved.lines) {
        lines[l] = Some(*x);
    }
    let mut rec = Reconstruction {
        frame: Frame::Projective,
        cameras,
        points,
        lines,
        stats: BTreeMap::new(),
    };
    rec.stats = reprojection_stats(&rec, &tracks)?.to_stats();
    rec.stats.extend(solved.stats);
    rec.stats
        .insert("views_used".into(), serde_json::json!(views));
    if let Some(path) = &a.output {
        write_reconstruction(path, &rec)?;
    }
    if !a.quiet {
        println!(
            "mvg reconstruct: {} ({}), {} of {} views, {} of {} tracks{}",
            a.input.display(),
            used.as_str(),
            views.len(),
            tracks.views(),
            kept.len(),
            tracks.tracks(),
            match &line_tracks {
                Some(lt) => format!(", {} of {} line tracks", kept_lines.len(), lt.lines()),
                None => String::new(),
            }
        );
        for line in &solved.summary {
            println!("  {line}");
        }
        if let Some(path) = &a.output {
            println!("wrote {}", path.display());
        }
    }
    Ok(())
}

/// Projective factorization of the complete point tracks.
fn solve_points(work: &Tracks, opts: &FactorizeOptions) -> Result<Solved, Failure> {
    let f = factorize_tracks(work, opts)?;
    let mut stats = BTreeMap::new();
    stats.insert("method".into(), serde_json::json!("factorization"));
    stats.insert(
        "rank_gap".into(),
        serde_json::json!(f.info.rank_gap.is_finite().then_some(f.info.rank_gap)),
    );
    stats.insert(
        "conditioning".into(),
        serde_json::json!(f.info.conditioning),
    );
    stats.insert("warnings".into(), serde_json::json!(f.info.warnings));
    let mut summary = vec![
        format!(
            "projective factorization ({} start, {} chain, {} balancing, {})",
            f.info.start,
            f.info.chain.unwrap_or("no"),
            f.info.balancing,
            f.info.rank4_method
        ),
        format!(
            "mean 2D error {:.6} px, normalized cost {:.6} px, sigma1/sigma4 {:.3}, sigma4/sigma5 {:.3}, factorizations {}",
            f.info.mean_error_px,
            f.info.normalized_cost_px,
            f.info.conditioning,
            f.info.rank_gap,
            f.info.factorizations
        ),
    ];
    summary.extend(f.info.warnings.iter().map(|w| format!("warning: {w}")));
    Ok(Solved {
        cameras: f.cameras,
        points: f.points,
        lines: Vec::new(),
        stats,
        summary,
    })
}

/// Joint factorization of the complete point and line tracks of the used views.
fn solve_with_lines(
    work: &Tracks,
    views: &[usize],
    tracks: &LineTracks,
    kept_lines: &[usize],
    opts: &FactorizeOptions,
) -> Result<Solved, Failure> {
    let f = factorize_block(work, views, tracks, kept_lines, opts)?;
    // Flagged lines and links in the input's numbering.
    let reasons: Vec<(usize, String)> = f
        .flagged_reasons(Some(views))
        .into_iter()
        .map(|(q, why)| (kept_lines[q], why))
        .collect();
    let flagged: Vec<serde_json::Value> = reasons
        .iter()
        .map(|(l, why)| serde_json::json!({"line": l, "reason": why}))
        .collect();
    let links: Vec<[usize; 2]> = f.links.iter().map(|&(p, c)| [views[p], views[c]]).collect();
    let mut stats = BTreeMap::new();
    stats.insert(
        "method".into(),
        serde_json::json!("factorization with lines"),
    );
    stats.insert("line_error_px".into(), serde_json::json!(f.line_error_px));
    stats.insert("warnings".into(), serde_json::json!(f.warnings));
    stats.insert("flagged_lines".into(), serde_json::json!(flagged));
    stats.insert("links".into(), serde_json::json!(links));
    stats.insert("factorizations".into(), serde_json::json!(f.factorizations));
    let mut summary = vec![format!(
        "joint point and line factorization ({} chain, factorizations {})",
        opts.chain.as_str(),
        f.factorizations
    )];
    summary.push(format!(
        "mean 2D point error {:.6} px, mean line error {:.6} px (segment ends to reprojected lines)",
        f.point_error_px, f.line_error_px
    ));
    summary.extend(
        reasons
            .iter()
            .map(|(l, why)| format!("warning: line {l}: {why}")),
    );
    summary.extend(f.warnings.iter().map(|w| format!("warning: {w}")));
    Ok(Solved {
        cameras: f.cameras,
        points: f.points,
        lines: f.lines,
        stats,
        summary,
    })
}
